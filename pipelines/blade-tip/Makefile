# The cooled turbine-blade tip study (the paper's section VI, Table 1): the number
# of dust holes (equal diameters, the total hole area of seven holes of radius
# 0.25 mm kept, equally spaced along a cubic through the tip's camber line)
# times the squealer trench's depth (set by free-form deformation of the trench
# tool's floor), on the shipped blade. Each case: the sculpted field (sdfedit,
# ffd), the octree (octmesh, refined at the tip), five layers (layermesh),
# meshcheck's gates (orthogonal quality >= 0.15), the FLUENT file, OpenFOAM's
# checkMesh and a potential flow solved on it by OpenFOAM (potentialFoam).
#
#   make -f pipelines/blade-tip/Makefile [RES=coarse|fine|ci] [BIN=build/bin] -j 2
#
# run in the folder the cases and results.csv go to (Makefile.examples blade-doe
# uses out/blade-doe). RES=coarse (default) is the demo's resolution; fine is
# the production setting; ci is a 2x2 study too coarse for the holes, for the tests.

STUDY_DIR := $(patsubst %/,%,$(dir $(abspath $(lastword $(MAKEFILE_LIST)))))
SOURCE := $(abspath $(STUDY_DIR)/../..)
RES ?= coarse

PARAMS := holes depth
ifeq ($(RES),ci)
holes := 4 10
depth := 0.5 0.9
VOXELS := 192
OCTMESH_FLAGS := --level 5,tip=6,trench_floor=6,dust_hole=6 --cells-between-levels 2
else ifeq ($(RES),fine)
holes := 4 7 10
depth := 0.5 0.7 0.9
VOXELS := 768
OCTMESH_FLAGS := --level 7,tip=8,trench_floor=8,dust_hole=9 --cells-between-levels 2
else ifeq ($(RES),coarse)
holes := 4 7 10
depth := 0.5 0.7 0.9
VOXELS := 384
OCTMESH_FLAGS := --level 6,tip=7,trench_floor=7,dust_hole=8 --cells-between-levels 2
else
$(error RES=$(RES): use coarse, fine or ci)
endif
# The domain: the blade in a passage, the casing 2 mm above the flat tip (z 148.3;
# layermesh refuses a 1 mm gap, whose layer region reaches the casing), the
# stream in at x min and out at x max (the flow on each mesh, blade.flow.ok:
# potentialFoam), symmetry sides, the hub wall below the root.
OCTMESH_FLAGS += --domain=-16.7,-10,95.3,17.4,13.1,150.3 \
  --boundary xmin=inlet:velocity-inlet,xmax=outlet:pressure-outlet,ymin=side:symmetry,ymax=side:symmetry,zmin=hub:wall,zmax=casing:wall

CASE_TARGETS := trench.vdb blade.vdb blade.oct.lmsh blade.layers.lmsh blade.check.ok blade.msh blade.foam.ok blade.flow.ok \
  tip_field_z.png tip_field_x.png tip_mesh_z.png tip_mesh_x.png cooling_mesh_y.png flow_speed_y.png flow_speed_x.png
# The study's own pictures: the field before the edit (the shipped blade's, the
# same for every case), cut as each case's field is.
STUDY_TARGETS := base/tip_field_z.png base/tip_field_x.png
# The response surfaces: cells, the worst orthogonal quality, the share of the
# wall under all five layers, and the wetted area of the tip and of the holes.
SURFACES := cells min_orthogonal_quality coverage_full_percent wall_area_tip wall_area_dust_hole
# (two values a parameter cannot carry a quadratic: the small study has none)
ifeq ($(RES),ci)
SURFACES :=
endif
BIN ?= $(SOURCE)/build/bin
include $(STUDY_DIR)/../doe.mk

LAYERMESH_FLAGS := --layers 5

# The blade and the tools made from it, shared by every case: the trench is the
# blade shrunk by its wall (0.4 mm) above the floor of the 0.7 mm trench (z 147.6,
# the flat tip at 148.3); the cooling passage the blade shrunk by 0.5 mm between
# z 122 and 147, fed through the root by a supply channel (below).
BLADE_STL := $(SOURCE)/tests/data/geometry/turbine_blade_vtk.stl.gz
base/blade.vdb: $(BLADE_STL) $(STL2SDF)
	@$(STEP) stl2sdf $@ $(STL2SDF) $<:wall_blade:wall --resolution $(VOXELS) --report base/blade.stl2sdf.json -o $@
base/trench_tool.vdb: base/blade.vdb $(SDFEDIT)
	@$(STEP) sdfedit $@ $(SDFEDIT) $< --offset=-0.4 --intersect 'halfspace at=0,0,147.6 axis=0,0,-1' -o $@
base/passage_tool.vdb: base/blade.vdb $(SDFEDIT)
	@$(STEP) sdfedit $@ $(SDFEDIT) $< --offset=-0.5 --intersect 'box size=40,40,25 at=0,0,134.5' -o $@

# The trench depth by FFD: a lattice of 2 x 2 x 2 points over the tip (z 146 to
# 149.5) whose bottom points move up or down; the floor at z 147.6 moves by
# (1 - t) of that, t = (147.6 - 146) / 3.5. Depth D moves it by 0.7 - D.
floor_move = $(shell python3 -c "print(repr((0.7 - $(1)) / (1 - 1.6 / 3.5)))")
$(CASES_DIR)/%/trench.vdb: base/trench_tool.vdb $(FFD)
	@$(STEP) ffd $@ $(FFD) $< --lattice 2,2,2 --box=-20,-20,146,20,20,149.5 \
	  --move '*,*,0=0,0,$(call floor_move,$(call param,depth,$*))' --report $(@D)/trench.ffd.json -o $@

# N holes of radius 0.25 sqrt(7 / N) (the area of seven of 0.25 mm), 2 mm long,
# vertical, along the cubic of examples/blade_tip_holes.sdfedit.
hole_radius = $(shell python3 -c "print(round(0.25 * (7 / $(1)) ** 0.5, 6))")
CAMBER := -7,2.9,147.1;-4.5,3.29,147.1;-1.5,3.06,147.1;1.5,2.29,147.1;4.5,0.97,147.1;6.5,-0.35,147.1
#
# The supply channel: radius 0.9 mm, vertical, from z 109.2 in the root up into
# the passage, where the blade is at least 1.45 mm thick all the way (x -4, y 2.4),
# so its wall is 0.55 mm or more. Its bottom, the coolant's way in, is the face
# of a plug put back into it (--union: the plug's top at z 109.2 becomes the
# surface there, with the plug's zone): the coolant inlet, a velocity inlet that
# foam_solve feeds like the main one (its name starts with inlet).
SUPPLY := --subtract 'cylinder r=0.9 h=14.5 at=-4,2.4,116.25 zone=supply' \
  --union 'cylinder r=1 h=0.6 at=-4,2.4,108.9 zone=inlet_coolant:velocity-inlet'
$(CASES_DIR)/%/blade.vdb: base/blade.vdb $(CASES_DIR)/%/trench.vdb base/passage_tool.vdb $(SDFEDIT)
	@$(STEP) sdfedit $@ $(SDFEDIT) $< --intersect 'halfspace at=0,0,148.3 zone=tip' \
	  --subtract 'vdb $(@D)/trench.vdb zone=trench_floor' --subtract 'vdb base/passage_tool.vdb zone=passage' $(SUPPLY) \
	  --subtract 'cylinder r=$(call hole_radius,$(call param,holes,$*)) h=2 zone=dust_hole pattern count=$(call param,holes,$*) degree=3 align=0,0,1 fit=$(CAMBER)' \
	  --report $(@D)/blade.sdfedit.json -o $@

# Pictures of each case: the field cut through the row of holes and across the
# tip (the paper's Figure 11), and the layered mesh cut the same ways (Figure 12).
SDFSLICE := $(BIN)/sdfslice
MESHSLICE := $(BIN)/meshslice
TIP_z := --axis z --at 147.1 --window=-12,-10,14,8 --width 1200
TIP_x := --axis x --at 0 --window=-1,142,6,150 --width 700
# The field before the edit, the same for every case: the shipped blade's.
base/tip_field_%.png: base/blade.vdb $(SDFSLICE)
	@$(STEP) sdfslice $@ $(SDFSLICE) $< $(TIP_$*) -o $@
$(CASES_DIR)/%/tip_field_z.png: $(CASES_DIR)/%/blade.vdb $(SDFSLICE)
	@$(STEP) sdfslice $@ $(SDFSLICE) $< $(TIP_z) -o $@
$(CASES_DIR)/%/tip_field_x.png: $(CASES_DIR)/%/blade.vdb $(SDFSLICE)
	@$(STEP) sdfslice $@ $(SDFSLICE) $< $(TIP_x) -o $@
$(CASES_DIR)/%/tip_mesh_z.png: $(CASES_DIR)/%/blade.layers.lmsh $(MESHSLICE)
	@$(STEP) meshslice $@ $(MESHSLICE) $< $(TIP_z) -o $@
$(CASES_DIR)/%/tip_mesh_x.png: $(CASES_DIR)/%/blade.layers.lmsh $(MESHSLICE)
	@$(STEP) meshslice $@ $(MESHSLICE) $< $(TIP_x) -o $@
# The cooling: the supply channel from its inlet up into the passage, cut
# along the blade (y 2.4, through the channel's axis).
COOLING_y := --axis y --at 2.4 --window=-12,104,12,150.3 --width 600
$(CASES_DIR)/%/cooling_mesh_y.png: $(CASES_DIR)/%/blade.layers.lmsh $(MESHSLICE)
	@$(STEP) meshslice $@ $(MESHSLICE) $< $(COOLING_y) -o $@
# The flow's speed (foam_solve's speed.txt, per cell of the mesh, as a multiple
# of the stream's) on the same cut, and across the tip up to the casing; blue
# still, red three times the stream or more.
SPEED = --values $(@D)/blade.flow/speed.txt --range 0,3
$(CASES_DIR)/%/flow_speed_y.png: $(CASES_DIR)/%/blade.flow.ok $(CASES_DIR)/%/blade.layers.lmsh $(MESHSLICE)
	@$(STEP) meshslice $@ $(MESHSLICE) $(@D)/blade.layers.lmsh $(SPEED) $(COOLING_y) -o $@
$(CASES_DIR)/%/flow_speed_x.png: $(CASES_DIR)/%/blade.flow.ok $(CASES_DIR)/%/blade.layers.lmsh $(MESHSLICE)
	@$(STEP) meshslice $@ $(MESHSLICE) $(@D)/blade.layers.lmsh $(SPEED) --axis x --at 0 --window=-2,143,6,150.3 --width 700 -o $@
