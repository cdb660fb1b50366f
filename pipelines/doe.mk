# doe.mk — a design-of-experiment study as a Makefile. A study sets
#
#   PARAMS := holes depth          the parameters' names (letters and digits)
#   holes := 4 7 10                each one's values: the cases are the full factorial,
#   depth := 0.3 0.5 0.7           first parameter slowest
#   (or CASES_CSV := cases.csv     one case per row, a header of parameter names)
#   CASE_TARGETS := blade.vdb blade.oct.lmsh blade.layers.lmsh blade.check.ok blade.foam.ok
#                                  what a case must make, in its folder, to pass,
#                                  and what it keeps (a file between steps that is
#                                  not listed is deleted once used, as Make does)
#   (STUDY_TARGETS := base/blade_before.png
#                                  files of the study as a whole, made with the
#                                  cases; one failing fails no case; set, like
#                                  CASE_TARGETS, before this file is included)
#
# and the rule that puts each case's first file in its folder, with the values
# taken from the folder's name by $(call param,NAME,$*), e.g.
#
#   $(CASES_DIR)/%/blade.vdb: base.vdb
#   	@$(STEP) sdfedit $@ $(SDFEDIT) $< --script holes-$(call param,holes,$*).sdfedit -o $@
#
# then includes this file. The steps from there on are common.mk's pattern
# rules; their FLAGS may depend on the case as $(call param,NAME,$(call case_of,$@)).
#
#   make -j N            every case (side by side), then results.csv, results.json
#                        and "N/M cases passed" (exit 1 when any case failed)
#   make results         the tables, the surfaces and the summary again, from what is on disk
#
# A case is a folder $(CASES_DIR)/NAME-VALUE_NAME-VALUE (holes-7_depth-0.5), done
# when its case.done is there. Cases are made with make -k, so one case's failure
# does not stop the others; its failed.txt says which step failed and its last
# message, which the summary prints. Make's timestamps mean a rerun redoes only
# what a change touched: a new parameter value adds cases, a changed input or a
# rebuilt tool redoes its steps and those after them, in the cases it feeds, and
# a deleted file of CASE_TARGETS is made again.

include $(dir $(lastword $(MAKEFILE_LIST)))common.mk

CASES_DIR ?= cases
DOE := python3 $(PIPELINES)/doe.py
comma := ,
empty :=
space := $(empty) $(empty)

ifdef CASES_CSV
CASES := $(shell $(DOE) cases --csv $(CASES_CSV) || echo DOE_ERROR)
else
CASES := $(shell $(DOE) cases $(foreach p,$(PARAMS),$(p)=$(subst $(space),$(comma),$(strip $($(p))))) || echo DOE_ERROR)
endif
ifneq ($(filter DOE_ERROR,$(CASES)),)
$(error the study's parameters cannot make cases (the message above says why))
endif

# $(call param,NAME,CASE): the value of parameter NAME in case CASE's name.
param = $(patsubst $(1)-%,%,$(filter $(1)-%,$(subst _, ,$(2))))
# $(call case_of,FILE): the case a file of a case folder belongs to.
case_of = $(notdir $(patsubst %/,%,$(dir $(1))))

CASE_DONE := $(foreach c,$(CASES),$(CASES_DIR)/$(c)/case.done)

.DEFAULT_GOAL := study
.PHONY: study results cases

# The study's own Makefile, for the inner makes (it may be given by -f).
STUDY_MAKEFILE := $(firstword $(MAKEFILE_LIST))

STUDY_TARGETS ?=
.PHONY: study-files
study-files: $(STUDY_TARGETS)
	@:

study:
	@$(MAKE) --no-print-directory -f $(STUDY_MAKEFILE) -k study-files $(CASE_DONE) || true
	@$(MAKE) --no-print-directory -f $(STUDY_MAKEFILE) results

# SURFACES: columns of results.csv to fit a response surface to (rsfit: the
# full quadratic in the parameters, surface_COLUMN.json and, for two
# parameters, surface_COLUMN.png), from the cases that passed (results_passed.csv);
# a surface that cannot be fitted (too few cases passed) is said in its log
# surface_COLUMN.rsfit.log and does not stop the others.
SURFACES ?=
RSFIT := $(BIN)/rsfit

results:
	@$(DOE) collect --cases-dir $(CASES_DIR) --done case.done -o results.csv --json results.json \
	  --passed results_passed.csv $(CASES)
	@$(foreach y,$(SURFACES),$(STEP) rsfit surface_$(y).json $(RSFIT) results_passed.csv --x $(subst $(space),$(comma),$(PARAMS)) \
	  --y $(y) $(if $(filter 2,$(words $(PARAMS))),--png surface_$(y).png) -o surface_$(y).json || true;)
	@$(DOE) summary results.json

cases:
	@printf '%s\n' $(CASES)

# One explicit rule per case, so that its targets are not intermediate files
# (one missing is made again even when the files before it are older).
define case_rule
$(CASES_DIR)/$(1)/case.done: $(addprefix $(CASES_DIR)/$(1)/,$(CASE_TARGETS))
	@touch $$@
endef
$(foreach c,$(CASES),$(eval $(call case_rule,$(c))))
