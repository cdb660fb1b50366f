# common.mk — what every levelmesh pipeline shares: a strict shell, outputs
# deleted when their recipe fails (so Make never takes a half-written file for
# done), the tool paths, and one pattern rule per step of the chain
#
#   NAME.stl  -> NAME.vdb                 stl2sdf     $(STL2SDF_FLAGS)
#   NAME.vdb  -> NAME.sculpted.vdb        sdfedit     $(SDFEDIT_FLAGS)
#   NAME.vdb  -> NAME.deformed.vdb        ffd         $(FFD_FLAGS)
#   NAME.vdb  -> NAME.oct.lmsh            octmesh     $(OCTMESH_FLAGS)
#   NAME.oct.lmsh + NAME.vdb -> NAME.layers.lmsh      layermesh $(LAYERMESH_FLAGS)
#   NAME.layers.lmsh -> NAME.check.ok     meshcheck   $(MESHCHECK_FLAGS) (the gates)
#   NAME.layers.lmsh -> NAME.msh          mesh2fluent $(MESH2FLUENT_FLAGS)
#   NAME.msh  -> NAME.foam.ok             fluent3DMeshToFoam + checkMesh ("Mesh OK.")
#
# Each step writes its --report next to its output (NAME.<tool>.json) and its
# messages to NAME.<tool>.log; when a step fails, the reason (the step and the
# last line it printed) goes to failed.txt in the output's folder, which the
# study's summary shows. The FLAGS are recursive variables, so a study may make
# them depend on the case: $(call param,holes,$(call case_of,$@)) in doe.mk.
# Every step depends on its tool's binary too: a rebuilt tool redoes its steps.
#
# Include it (with BIN set to the built tools' folder if not build/bin) from a
# study's Makefile; pipelines/doe.mk includes it for design-of-experiment studies.

SHELL := bash
.SHELLFLAGS := -euo pipefail -c
.DELETE_ON_ERROR:
.SUFFIXES:
# Make's built-in rules that match any file (checking it out of RCS or SCCS)
# are cancelled: no pipeline file comes from version control.
%: %,v
%: RCS/%,v
%: RCS/%
%: s.%
%: SCCS/s.%
# A file made only as a step towards another (an intermediate file) is deleted
# once that is made, as Make does; name every file to keep as a target or a
# prerequisite (doe.mk: in CASE_TARGETS), and a rerun redoes only what changed.

PIPELINES := $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))
BIN ?= build/bin
STL2SDF := $(BIN)/stl2sdf
SDFEDIT := $(BIN)/sdfedit
FFD := $(BIN)/ffd
OCTMESH := $(BIN)/octmesh
LAYERMESH := $(BIN)/layermesh
MESHCHECK := $(BIN)/meshcheck
MESH2FLUENT := $(BIN)/mesh2fluent
FOAM_CHECK := $(PIPELINES)/foam_check.sh
FOAM_SOLVE := $(PIPELINES)/foam_solve.py

STL2SDF_FLAGS ?= --resolution 256
SDFEDIT_FLAGS ?=
FFD_FLAGS ?=
OCTMESH_FLAGS ?= --level 6
LAYERMESH_FLAGS ?= --layers 5
MESHCHECK_FLAGS ?= --min-orthogonal-quality 0.15 --max-boundary-skewness 4
MESH2FLUENT_FLAGS ?=
# e.g. "mpirun -np 2": octmesh runs under it (the same bytes for any rank count).
MPIRUN ?=

# $(STEP) NAME $@ COMMAND...: COMMAND as step NAME of the target (step.sh: its
# messages in a log beside the target, failed.txt with the reason on failure).
STEP := $(PIPELINES)/step.sh

%.vdb: %.stl $(STL2SDF)
	@$(STEP) stl2sdf $@ $(STL2SDF) $< $(STL2SDF_FLAGS) --report $*.stl2sdf.json -o $@

%.sculpted.vdb: %.vdb $(SDFEDIT)
	@$(STEP) sdfedit $@ $(SDFEDIT) $< $(SDFEDIT_FLAGS) --report $*.sdfedit.json -o $@

%.deformed.vdb: %.vdb $(FFD)
	@$(STEP) ffd $@ $(FFD) $< $(FFD_FLAGS) --report $*.ffd.json -o $@

%.oct.lmsh: %.vdb $(OCTMESH)
	@$(STEP) octmesh $@ $(MPIRUN) $(OCTMESH) $< $(OCTMESH_FLAGS) --report $*.octmesh.json -o $@

%.layers.lmsh: %.oct.lmsh %.vdb $(LAYERMESH)
	@$(STEP) layermesh $@ $(LAYERMESH) $< --sdf $*.vdb $(LAYERMESH_FLAGS) --report $*.layermesh.json -o $@

# The gates: meshcheck's exit 1 fails the step (its report stays, to say why).
%.check.ok: %.layers.lmsh $(MESHCHECK)
	@$(STEP) meshcheck $@ $(MESHCHECK) $< $(MESHCHECK_FLAGS) --report $*.meshcheck.json && touch $@

%.msh: %.layers.lmsh $(MESH2FLUENT)
	@$(STEP) mesh2fluent $@ $(MESH2FLUENT) $< $(MESH2FLUENT_FLAGS) --report $*.mesh2fluent.json -o $@

%.foam.ok: %.msh $(FOAM_CHECK)
	@$(STEP) foam $@ $(FOAM_CHECK) $< $*.foam && touch $@

# A flow on the mesh (foam_solve.py: potentialFoam at unit speed from the inlet*
# patches to the outlet* ones, the speed judged): needs octmesh --boundary with an
# inlet and an outlet. Its figures go to $*.flow.json for the study's tables.
%.flow.ok: %.foam.ok $(FOAM_SOLVE)
	@$(STEP) flow $@ python3 $(FOAM_SOLVE) $*.foam $*.flow --report $*.flow.json && touch $@
