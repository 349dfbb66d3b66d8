# gib-reference: two commands on a fresh machine
#   make reproduce   create .venv, install, run 01 -> 06, print the result table
#   make test        create .venv, install, run the test suite
# Targets are files: a rerun skips what is done (and redoes a stage whose script changed). reproduce trains JOBS (default: the number of cores) policies at once.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
export MUJOCO_GL ?= egl
export MPLBACKEND ?= Agg

SEEDS    ?= 0 1 2 3 4
HARM_KINDS ?= dropped hesitation missed_grasp partial_close placed_outside pushed_object
HARM_SEEDS ?= 0 1 2
METHODS  ?= all oracle oracle_subtask bed deminf lof s2i gib
# rho: auto is 04's label-free rule (RHO_RULE below says which); an integer fixes it
RHO      ?= auto
# STEPS: 05's gradient steps (empty: 05's default, 11900 at batch 32, docs/policy_recipe.md);
# e.g. make reproduce STEPS=3000 SEEDS=0 for a quick, undertrained look
STEPS    ?=
STEPS_FLAG := $(if $(STEPS),--steps $(STEPS))
# TRAIN_FLAGS: more 05 flags for every policy of reproduce and the studies, e.g. another recipe
# (docs/policy_recipe.md). The committed tables made before #37 used the earlier recipe:
#   make reproduce TRAIN_FLAGS="--batch-size 128 --steps 12000 --prediction epsilon"
TRAIN_FLAGS ?=
EPISODES ?= 100
# make foreign's folder for the robosuite file and its artifacts (git-ignored)
FOREIGN_OUT ?= data_rs
# RHOS: make rho-sweep's grid (a measurement axis, not a default). The crowd's, where most demos
# have an error, reaches further: 120 of the 158 subtasks present in collection 0
RHOS     ?= $(if $(filter crowd,$(CONFIG)),0 30 60 90 120,0 10 20 30 40 50 60)
# JOBS policies train at once (default: one per core) with one torch thread each: on 2 cores two at
# once is faster than one at a time with two threads (measured at batch 128: 130 ms/step each, against
# 240 when oversubscribed).
NPROC    := $(shell nproc 2>/dev/null || echo 2)
JOBS     ?= $(NPROC)
# one thread each, whatever JOBS: a policy's bytes depend on its thread count, so make's files never depend on
# JOBS, and 05's own default (1) builds them by hand (docs/policy_recipe.md)
THREADS  ?= 1

.PHONY: reproduce test venv lock robosuite-venv robosuite-lock table1 rho-sweep learning-curve harm headroom foreign lerobot multimodal multimodal-policies figures clean FORCE
.DEFAULT_GOAL := reproduce

# make venv installs requirements.lock: every package pinned exactly, so a fresh machine rebuilds the same arrays
# (tests/test_lock.py). To move the pins: edit requirements.txt (the direct dependencies), run `make lock`, then
# make test (the fingerprint test says whether the default collection's arrays moved; if so, see docs/reference.md).
venv: $(VENV)/.installed
$(VENV)/.installed: requirements.lock
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -r requirements.lock
	touch $@

lock: requirements.txt
	rm -rf .lock-venv && $(PYTHON) -m venv .lock-venv && .lock-venv/bin/python -m pip install -q -r requirements.txt
	( echo "# Every package make venv installs, pinned: made by make lock from requirements.txt. Do not edit by hand."; \
	  .lock-venv/bin/python -m pip freeze --exclude-editable ) > requirements.lock.tmp
	mv requirements.lock.tmp requirements.lock && rm -rf .lock-venv

test: $(VENV)/.installed
	$(PY) -m pytest -q tests

TRAIN_DEPS := 05_train_policy.py gib/diffusion.py gib/io.py gib/schema.py
EVAL_DEPS   = 06_eval.py gib/diffusion.py gib/io.py gib/schema.py $(SIM_DEPS)

# ---- the data set ----------------------------------------------------------
# CONFIG names 01's data set (01_collect.py --help): crowd (the default: five lay users, 60 demos, into
# data/ runs/ results/ figures/) or expert-rich (40 expert + 30 lay demos, the paper's Mug-like case, into
# expert-rich/data/ expert-rich/runs/ expert-rich/results/ figures/expert-rich/), so the two never overwrite
# each other. figures/ is not committed: `make figures` copies a finished run's figures to docs/figures/.
CONFIG ?= crowd
P := $(if $(filter crowd,$(CONFIG)),,$(CONFIG)/)
FIG := $(if $(P),figures/$(CONFIG),figures)

# Method choices. Empty means the stage's own default, which is the crowd's (each chosen on held-out
# collections, never from the labels of the data scored): BED's m 0.3 (docs/bed_m.md), three BED runs
# pooled (docs/pooling.md), 04's --scoring robust (docs/scoring.md), rho by Otsu's rule (docs/rho_rule.md).
# So for the crowd the Makefile passes no method flags, and `python 0N_*.py` with no flags builds the same
# files. The expert-rich set keeps the paper's scoring, m 0.5, one BED run and the tolerance rule.
#   BED_M     02 --m                 BED_POOL  the BED seeds pooled besides 0 (02 --pool-seeds, 04 --bed-pool);
#   SCORING   04 --scoring                     'none': one BED run
#   RHO_RULE  04 --rho-rule (under RHO=auto)
# square-d12 (robosuite's Square, issue #48) keeps the crowd's defaults: what a user runs with no flags
ifneq ($(filter crowd square-d12,$(CONFIG)),)
BED_M    ?=
BED_POOL ?=
SCORING  ?=
RHO_RULE ?=
else
BED_M    ?= 0.5
BED_POOL ?= none
SCORING  ?= paper
RHO_RULE ?= tolerance
endif
# 1 2: 02's default --pool-seeds (gib/scoring.py POOL_SEEDS), named here for make's file list
POOL_SEEDS := $(if $(BED_POOL),$(filter-out none 0,$(BED_POOL)),1 2)
POOL_FILES := $(foreach s,$(POOL_SEEDS),$(P)data/bed_s$(s).npz)
BED_FLAGS  := $(if $(BED_M),--m $(BED_M)) $(if $(BED_POOL),--pool-seeds $(POOL_SEEDS))
SCORE_FLAGS := $(if $(SCORING),--scoring $(SCORING)) $(if $(BED_POOL),--bed-pool $(or $(POOL_FILES),none))
RHO_FLAG   := $(if $(filter-out auto,$(RHO)),--rho $(RHO),$(if $(RHO_RULE),--rho-rule $(RHO_RULE)))

# ---- make's own files: a stamp, so that a hand run's file under make's name is rebuilt ------------------
# Every file make writes gets a stamp beside it (<file>.made: its sha256 as make wrote it). A stage run by hand
# names a variant after its settings (gib/names.py), so it never meets make's name in the default tree; in make's
# other trees (CONFIG=expert-rich, headroom/...) a hand run with the stages' defaults can. Each make run first
# gives such a file (its bytes differ from its stamp) the oldest time stamp, so make rebuilds it (issue #49).
STAMP = sha256sum $(1) > $(1).made
STALE := $(shell for s in $$(find . -name '*.made' -not -path './.venv/*' -not -path './.rs-venv/*' -not -path './.git/*' 2>/dev/null); do \
           f=$${s%.made}; if [ -f "$$f" ] && ! sha256sum --status -c "$$s" 2>/dev/null; then touch -d @0 "$$f"; echo "$$f"; fi; done)
$(if $(STALE),$(info make: $(STALE): other bytes than make wrote there (a run by hand?), so make rebuilds them))

# robosuite's Square (CONFIG=square-d12, make table1) is collected and rolled out in robosuite's venv, and
# segmented by its subtask signals (03 --source env: MimicGen's annotations, as the paper's simulation used)
RS_VENV := .rs-venv
ifeq ($(CONFIG),square-d12)
SIM_PY    := $(RS_VENV)/bin/python
SIM_VENV  := $(RS_VENV)/.installed
SIM_DEPS  := gib/robosuite_tasks.py
SEG_FLAGS := --source env
else
SIM_PY    := $(PY)
SIM_VENV  := $(VENV)/.installed
SIM_DEPS  := gib/env.py gib/robot.py
SEG_FLAGS :=
endif

# ---- the pipeline ---------------------------------------------------------
$(P)data/demos.hdf5: 01_collect.py $(SIM_DEPS) | $(VENV)/.installed $(SIM_VENV)
	$(SIM_PY) 01_collect.py $(if $(P),--config $(CONFIG)) --out $@ --figures $(FIG)  # seed 0, low-dim
	$(call STAMP,$@)

# bed_m.txt records BED_M and changes only when it does, so that a new m retrains BED (a new BED_POOL only
# adds the runs it lacks); scoring.txt records SCORING and BED_POOL, rho_rule.txt also RHO and RHO_RULE, so
# that a new choice rebuilds the masks that depend on it (the rho sweep's fixed-rho masks: scoring.txt only)
$(P)data/bed_m.txt: FORCE
	@mkdir -p $(@D); echo "$(BED_M)" | cmp -s - $@ || echo "$(BED_M)" > $@
$(P)data/scoring.txt: FORCE
	@mkdir -p $(@D); echo "$(SCORE_FLAGS)" | cmp -s - $@ || echo "$(SCORE_FLAGS)" > $@
$(P)data/rho_rule.txt: FORCE
	@mkdir -p $(@D); echo "$(RHO_FLAG) $(SCORE_FLAGS)" | cmp -s - $@ || echo "$(RHO_FLAG) $(SCORE_FLAGS)" > $@
FORCE:

# one 02 run trains BED at seed 0 (data/bed.npz, its figures) and at each pool seed (data/bed_s<seed>.npz)
$(P)data/bed.npz $(POOL_FILES) &: $(P)data/demos.hdf5 $(P)data/bed_m.txt 02_bed.py gib/nets.py
	$(PY) 02_bed.py --data $< --out $(P)data/bed.npz --figures $(FIG) $(BED_FLAGS)
	$(foreach f,$(P)data/bed.npz $(POOL_FILES),$(call STAMP,$(f));)

$(P)data/segments.npz: $(P)data/demos.hdf5 03_segment.py
	$(PY) 03_segment.py --data $< --out $@ --figure $(FIG)/segments.png $(SEG_FLAGS)
	$(call STAMP,$@)

SCORE_DEPS := 04_score.py gib/scoring.py gib/score_cli.py gib/schema.py gib/baselines.py gib/s2i.py gib/recovery.py
$(P)data/mask_%.npz: $(P)data/demos.hdf5 $(P)data/bed.npz $(POOL_FILES) $(P)data/rho_rule.txt $(P)data/segments.npz $(SCORE_DEPS)
	$(PY) 04_score.py --method $* $(RHO_FLAG) $(SCORE_FLAGS) --data $(P)data/demos.hdf5 --bed $(P)data/bed.npz \
	    --segments $(P)data/segments.npz --figures $(FIG) --out $@
	$(call STAMP,$@)

# runs/policy_<method>_s<seed>.pt and results/eval_<method>_s<seed>.json
define POLICY_RULES
$(P)runs/policy_$(1)_s$(2).pt: $(P)data/mask_$(1).npz $(P)data/demos.hdf5 $(TRAIN_DEPS)
	$(PY) 05_train_policy.py --data $(P)data/demos.hdf5 --mask $(P)data/mask_$(1).npz --seed $(2) \
	    --threads $(THREADS) $(STEPS_FLAG) $(TRAIN_FLAGS) --out $$@
	$$(call STAMP,$$@)
$(P)results/eval_$(1)_s$(2).json: $(P)runs/policy_$(1)_s$(2).pt $(EVAL_DEPS) | $(SIM_VENV)
	$(SIM_PY) 06_eval.py --policy $$< --episodes $(EPISODES) --out $$@
	$$(call STAMP,$$@)
endef
$(foreach m,$(METHODS),$(foreach s,$(sort $(SEEDS) $(HARM_SEEDS)),$(eval $(call POLICY_RULES,$(m),$(s)))))

EVALS := $(foreach m,$(METHODS),$(foreach s,$(SEEDS),$(P)results/eval_$(m)_s$(s).json))

$(P)results/table.md: $(EVALS)
	$(PY) 06_eval.py --summarize $(P)results/ --figure $(FIG)/success.png

# every mask's detection metrics in one table (recall by error kind included)
$(P)data/detection.md: $(foreach m,$(METHODS),$(P)data/mask_$(m).npz) 04_score.py gib/detection.py
	$(PY) 04_score.py --summarize $(P)data/

reproduce: $(VENV)/.installed
	$(MAKE) -j$(JOBS) $(P)data/detection.md $(P)results/table.md
	@cat $(P)data/detection.md $(P)results/table.md

# ---- the paper's Fig. 5: full-task success against rho (GiB masks) ---------
define RHO_MASK_RULE
$(P)data/mask_gib_rho$(1).npz: $(P)data/demos.hdf5 $(P)data/bed.npz $(POOL_FILES) $(P)data/scoring.txt $(P)data/segments.npz $(SCORE_DEPS)
	$(PY) 04_score.py --method gib --rho $(1) $(SCORE_FLAGS) --data $(P)data/demos.hdf5 --bed $(P)data/bed.npz --segments $(P)data/segments.npz \
	    --figures "" --detect-out $(P)data/detect_gib_rho$(1).json --out $$@
	$$(call STAMP,$$@)
endef
define RHO_RULES
$(P)runs/policy_gib_rho$(1)_s$(2).pt: $(P)data/mask_gib_rho$(1).npz $(TRAIN_DEPS)
	$(PY) 05_train_policy.py --data $(P)data/demos.hdf5 --mask $$< --seed $(2) --threads $(THREADS) $(STEPS_FLAG) $(TRAIN_FLAGS) --out $$@
$(P)results/rho/eval_gib_rho$(1)_s$(2).json: $(P)runs/policy_gib_rho$(1)_s$(2).pt $(EVAL_DEPS)
	$(SIM_PY) 06_eval.py --policy $$< --episodes $(EPISODES) --out $$@
endef
$(foreach r,$(RHOS),$(eval $(call RHO_MASK_RULE,$(r))))
$(foreach r,$(RHOS),$(foreach s,$(SEEDS),$(eval $(call RHO_RULES,$(r),$(s)))))

RHO_EVALS := $(foreach r,$(RHOS),$(foreach s,$(SEEDS),$(P)results/rho/eval_gib_rho$(r)_s$(s).json))

rho-sweep: $(VENV)/.installed
	$(MAKE) -j$(JOBS) $(RHO_EVALS) $(P)data/mask_gib.npz
	$(PY) 06_eval.py --rho-sweep $(P)results/rho/ $$(test -f $(P)data/detect_gib.json && echo --detect $(P)data) \
	    --out $(FIG)/rho_sweep.png  # --detect (marks, precision / recall) only where 04 had labels to measure

# ---- which errors hurt (issue #13): the ground-truth subtask mask with one error kind put back ----
# make harm (on the crowd, the default): per kind, a policy per seed on the ground-truth mask plus that kind's bad
# subtasks; the table compares each with the ground-truth mask (and All data: every kind put back),
# beside what GiB, LOF and DemInf remove of that kind. results/harm/table.md, figures/harm.png.
# (HARM_KINDS and HARM_SEEDS are set at the top; a kind absent from the data is refused by 04)
define HARM_MASK_RULE
$(P)data/harm/mask_oracle_subtask+$(1).npz: $(P)data/demos.hdf5 $(P)data/bed.npz $(P)data/segments.npz $(SCORE_DEPS)
	$(PY) 04_score.py --method oracle_subtask --put-back $(1) --rho 0 --data $(P)data/demos.hdf5 \
	    --bed $(P)data/bed.npz --segments $(P)data/segments.npz --figures "" --out $$@
endef
define HARM_RULES
$(P)runs/harm/policy_oracle_subtask+$(1)_s$(2).pt: $(P)data/harm/mask_oracle_subtask+$(1).npz $(TRAIN_DEPS)
	$(PY) 05_train_policy.py --data $(P)data/demos.hdf5 --mask $$< --seed $(2) --threads $(THREADS) $(STEPS_FLAG) $(TRAIN_FLAGS) --out $$@
$(P)results/harm/eval_oracle_subtask+$(1)_s$(2).json: $(P)runs/harm/policy_oracle_subtask+$(1)_s$(2).pt $(EVAL_DEPS)
	$(SIM_PY) 06_eval.py --policy $$< --episodes $(EPISODES) --out $$@
endef
define HARM_REF_RULE
$(P)results/harm/eval_$(1)_s$(2).json: $(P)results/eval_$(1)_s$(2).json
	mkdir -p $$(@D) && cp $$< $$@
endef
$(foreach k,$(HARM_KINDS),$(eval $(call HARM_MASK_RULE,$(k))))
$(foreach k,$(HARM_KINDS),$(foreach s,$(HARM_SEEDS),$(eval $(call HARM_RULES,$(k),$(s)))))
$(foreach m,oracle_subtask all,$(foreach s,$(HARM_SEEDS),$(eval $(call HARM_REF_RULE,$(m),$(s)))))
HARM_EVALS := $(foreach k,$(HARM_KINDS),$(foreach s,$(HARM_SEEDS),$(P)results/harm/eval_oracle_subtask+$(k)_s$(s).json)) \
              $(foreach m,oracle_subtask all,$(foreach s,$(HARM_SEEDS),$(P)results/harm/eval_$(m)_s$(s).json))

harm: $(VENV)/.installed
	$(MAKE) -j$(JOBS) $(HARM_EVALS) $(P)data/mask_gib.npz $(P)data/mask_lof.npz $(P)data/mask_deminf.npz
	$(PY) 06_eval.py --summarize $(P)results/harm --reference oracle_subtask --detect $(P)data \
	    --figure $(FIG)/harm.png

# ---- headroom study (issue #10): which crowd composition leaves room for subtask curation ----------
# make headroom: on held-out collection seed HR_COLLECT (never the default's 0), for each number of
# expert demos x lay demos x lay error rate, All data, Oracle, BED and the ground-truth subtask mask,
# HR_SEEDS training seeds each; one table per composition (headroom/e<E>_l<L>_r<R>/results/table.md:
# the ground-truth mask minus each, paired 95% intervals) and all of them in headroom/headroom.md.
# GiB is not trained here: the composition is chosen without looking at it. The error-rate axis was
# added after a seed-0 pilot (docs/headroom.md): at rate 0.3 the Oracle of 5 expert + 60 lay
# demos keeps 32 demos and saturates the policy.
HR_COLLECT ?= 101
HR_EXPERT  ?= 0 5 10 20
HR_LAY     ?= 40 60 80
HR_RATE    ?= 0.3 0.5
HR_SEEDS   ?= 0 1 2
# HR_GIVEUP: 01's --give-up for every cell. 'original' (the generator's first chances, the study's
# first two compositions) names folders e<E>_l<L>_r<R>; a chance adds _g<G>, e.g.
# headroom/e0_l60_r0.5_g1.0 (HR_GIVEUP=1.0: today's --config crowd).
HR_GIVEUP  ?= original
HR_MASKS   := all oracle bed oracle_subtask
# BED here keeps m = 0.5, one run and the paper's scoring, as when the composition was chosen (not the
# crowd's m = 0.3 and pooling, chosen later on held-out collections 101-103 of the chosen composition).
PAPER_BED   := --m 0.5 --pool-seeds
PAPER_SCORE := $(if $(filter-out auto,$(RHO)),--rho $(RHO),--rho-rule tolerance) --scoring paper --bed-pool none
HR := headroom
hr_dir = $(HR)/e$(1)_l$(2)_r$(3)$(if $(filter-out original,$(HR_GIVEUP)),_g$(HR_GIVEUP))
HR_DIRS := $(foreach e,$(HR_EXPERT),$(foreach l,$(HR_LAY),$(foreach r,$(HR_RATE),$(call hr_dir,$(e),$(l),$(r)))))
# $(1) expert demos, $(2) lay demos, $(3) lay error rate, $(4) their folder
define HR_DATA_RULES
$(4)/data/demos.hdf5: 01_collect.py gib/env.py gib/robot.py | $(VENV)/.installed
	$(PY) 01_collect.py --config crowd --n-expert $(1) --n-lay $(2) --error-rate $(3) \
	    --give-up $(HR_GIVEUP) --seed $(HR_COLLECT) --out $$@ --figures ""
$(4)/data/bed.npz: $(4)/data/demos.hdf5 02_bed.py gib/nets.py
	$(PY) 02_bed.py --data $$< --out $$@ --seed 0 $(PAPER_BED) --figures ""
$(4)/data/segments.npz: $(4)/data/demos.hdf5 03_segment.py
	$(PY) 03_segment.py --data $$< --out $$@ --figure ""
$(4)/data/mask_%.npz: $(4)/data/bed.npz $(4)/data/segments.npz $(SCORE_DEPS)
	$(PY) 04_score.py --method $$* $(PAPER_SCORE) --data $(4)/data/demos.hdf5 \
	    --bed $(4)/data/bed.npz --segments $(4)/data/segments.npz --figures "" --out $$@
$(4)/results/table.md: $(foreach m,$(HR_MASKS),$(foreach s,$(HR_SEEDS),$(4)/results/eval_$(m)_s$(s).json))
	$(PY) 06_eval.py --summarize $(4)/results --reference oracle_subtask --figure $(4)/success.png
endef
# $(1) a composition's folder, $(2) mask, $(3) seed
define HR_POLICY_RULES
$(1)/runs/policy_$(2)_s$(3).pt: $(1)/data/mask_$(2).npz $(TRAIN_DEPS)
	$(PY) 05_train_policy.py --data $(1)/data/demos.hdf5 --mask $$< --seed $(3) --threads $(THREADS) $(STEPS_FLAG) $(TRAIN_FLAGS) --out $$@
$(1)/results/eval_$(2)_s$(3).json: $(1)/runs/policy_$(2)_s$(3).pt $(EVAL_DEPS)
	$(SIM_PY) 06_eval.py --policy $$< --episodes $(EPISODES) --out $$@
endef
$(foreach e,$(HR_EXPERT),$(foreach l,$(HR_LAY),$(foreach r,$(HR_RATE),\
  $(eval $(call HR_DATA_RULES,$(e),$(l),$(r),$(call hr_dir,$(e),$(l),$(r)))))))
$(foreach d,$(HR_DIRS),$(foreach m,$(HR_MASKS),$(foreach s,$(HR_SEEDS),$(eval $(call HR_POLICY_RULES,$(d),$(m),$(s))))))
HR_TABLES := $(foreach d,$(HR_DIRS),$(d)/results/table.md)

headroom: $(VENV)/.installed
	$(MAKE) -j$(JOBS) $(HR_TABLES)
	for t in $(HR_TABLES); do echo "## $$t"; cat $$t; echo; done > $(HR)/headroom.md
	@cat $(HR)/headroom.md

# ---- learning curve: full-task success against the training budget ------------------
# On collection seed LC_COLLECT (not collection 0, which the tables report), so the budget is not
# chosen on the data the tables report: expert-rich collection 1 by default. One policy per (denoiser, mask, budget, seed): the cosine schedule
# depends on the budget, so a longer run's early checkpoint is not a shorter run.
# LC_CONFIG=crowd (issue #37): the crowd's curve, on held-out crowd collection 101 (the headroom study's,
# whose 12000-step All data and ground-truth policies it shares), All data and the ground-truth mask, to
# 24000 steps, into lc-crowd/ and figures/learning_curve_crowd.png.
LC_CONFIG    ?= expert-rich
ifeq ($(LC_CONFIG),crowd)
LC_COLLECT   ?= 101
LC_MASKS     ?= all oracle_subtask
LC_SEEDS     ?= 0 1 2
LC_BUDGETS   ?= 3000 6000 12000 24000
LC := lc-crowd
else
LC_COLLECT   ?= 1
LC_MASKS     ?= oracle all
LC_SEEDS     ?= 0 1
LC_BUDGETS   ?= 300 600 1500 3000 6000 12000
LC := lc
endif
LC_DENOISERS ?= unet
# the committed curves measure the recipe before #37 (batch 128, epsilon): the plateau docs/policy_recipe.md compares with
LC_RECIPE    ?= --batch-size 128 --prediction epsilon
LC_FIGURE := figures/learning_curve$(if $(filter crowd,$(LC_CONFIG)),_crowd).png

$(LC)/data/demos.hdf5: 01_collect.py gib/env.py gib/robot.py | $(VENV)/.installed
	$(PY) 01_collect.py --config $(LC_CONFIG) --seed $(LC_COLLECT) --out $@ --figures ""  # measured on it
$(LC)/data/bed.npz: $(LC)/data/demos.hdf5 02_bed.py gib/nets.py
	$(PY) 02_bed.py --data $< --out $@ --seed 0 $(PAPER_BED) --figures ""
$(LC)/data/segments.npz: $(LC)/data/demos.hdf5 03_segment.py
	$(PY) 03_segment.py --data $< --out $@ --figure ""
$(LC)/data/mask_%.npz: $(LC)/data/demos.hdf5 $(LC)/data/bed.npz $(LC)/data/segments.npz $(SCORE_DEPS)
	$(PY) 04_score.py --method $* $(PAPER_SCORE) --data $(LC)/data/demos.hdf5 --bed $(LC)/data/bed.npz \
	    --segments $(LC)/data/segments.npz --figures "" --out $@

# $(1) denoiser, $(2) mask, $(3) seed, $(4) budget
define LC_RULES
$(LC)/runs/$(1)_$(2)_n$(4)_s$(3).pt: $(LC)/data/mask_$(2).npz $(TRAIN_DEPS)
	$(PY) 05_train_policy.py --data $(LC)/data/demos.hdf5 --mask $$< --seed $(3) --threads $(THREADS) \
	    --denoiser $(1) --steps $(4) $(LC_RECIPE) $(TRAIN_FLAGS) --out $$@
$(LC)/results/eval_$(1)_$(2)_n$(4)_s$(3).json: $(LC)/runs/$(1)_$(2)_n$(4)_s$(3).pt $(EVAL_DEPS)
	$(SIM_PY) 06_eval.py --policy $$< --episodes $(EPISODES) --out $$@
endef
LC_EVALS :=
$(foreach d,$(LC_DENOISERS),$(foreach m,$(LC_MASKS),$(foreach s,$(LC_SEEDS),$(foreach n,$(LC_BUDGETS),\
  $(eval $(call LC_RULES,$(d),$(m),$(s),$(n)))\
  $(eval LC_EVALS += $(LC)/results/eval_$(d)_$(m)_n$(n)_s$(s).json)))))

learning-curve: $(VENV)/.installed
	$(MAKE) -j$(JOBS) $(LC_EVALS)
	$(PY) 06_eval.py --learning-curve $(LC)/results/ --out $(LC_FIGURE) | tee $(LC)/learning_curve.txt

# robosuite's venv (issue #48): robosuite needs mujoco 3.3.x, this project 4.x, so it has a venv and lock of its own,
# never needed by make test (its sim tests skip without it). robomimic 0.3.0 goes in with --no-deps, for
# measurements/foreign's check of its SequenceDataset only. make robosuite-lock remakes the lock from requirements.lock.
robosuite-venv: $(RS_VENV)/.installed
$(RS_VENV)/.installed: requirements-robosuite.lock
	test -x $(RS_VENV)/bin/python || $(PYTHON) -m venv $(RS_VENV)
	$(RS_VENV)/bin/python -m pip install -q -r requirements-robosuite.lock
	$(RS_VENV)/bin/python -m pip install -q --no-deps robomimic==0.3.0
	touch $@
robosuite-lock: requirements.lock
	rm -rf .rs-lock-venv && $(PYTHON) -m venv .rs-lock-venv
	grep -v '^#\|^mujoco\|^numpy' requirements.lock > .rs-lock-venv/base.txt   # mink 0.0.5 (robosuite's) needs numpy < 2
	.rs-lock-venv/bin/python -m pip install -q -r .rs-lock-venv/base.txt robosuite==1.5.2 mujoco==3.3.0
	( sed -n 1,3p requirements-robosuite.lock; .rs-lock-venv/bin/python -m pip freeze --exclude-editable ) > requirements-robosuite.lock.tmp
	mv requirements-robosuite.lock.tmp requirements-robosuite.lock && rm -rf .rs-lock-venv

# ---- Table I on robosuite's Square (issue #48, docs/table1.md) ------------------------------------------
# make table1: the D12 collection (40 expert + 30 lay demos, seed 0) in square-d12/, every Table I mask, 3 training
# seeds each, 100 paired robosuite episodes per policy, in JOBS lanes; reuses what is done. 24 policies: about
# 5 h on 2 cores (one policy 11 TFLOP, 13-14 min beside another; one evaluation 10-11 min and ~7 GB of memory).
T1_METHODS ?= all oracle bed lof deminf s2i gib oracle_subtask
T1_SEEDS   ?= 0 1 2
table1: $(VENV)/.installed $(RS_VENV)/.installed
	$(MAKE) reproduce CONFIG=square-d12 METHODS="$(T1_METHODS)" SEEDS="$(T1_SEEDS)"

# GiB on a robosuite-made data set (docs/own_data.md): its own venv (robosuite needs mujoco 3.x), not in CI
foreign: $(VENV)/.installed
	bash measurements/foreign/run.sh $(FOREIGN_OUT)

# GiB on a LeRobotDataset v3.0 (measurements/lerobot/): its own venv (lerobot needs torch < 2.11), not in CI
LR_OUT ?= lr
lerobot: $(VENV)/.installed
	bash measurements/lerobot/run.sh $(LR_OUT)

# the multimodal detection study (docs/multimodal.md): scratch in mm/, tables in measurements/multimodal/
multimodal: $(VENV)/.installed
	bash measurements/multimodal/run.sh mm

# its policies (24 at 05's default, 11 TFLOP and 16-21 min each with the evaluation: 3.2-4.2 h on 2 cores): JOBS lanes, then the table into mm/policies.txt
multimodal-policies: multimodal
	for l in $$(seq 0 $$(($(JOBS) - 1))); do JOBS=$(JOBS) TRAIN_FLAGS="$(TRAIN_FLAGS)" bash measurements/multimodal/policies.sh mm $$l & done; wait
	$(PY) measurements/multimodal/policies.py mm > mm/policies.txt && cat mm/policies.txt

# ---- the committed figures ----------------------------------------------------------------------
# The README's figures live in docs/figures/ and change only here: after make reproduce (and any study
# target), copy the run's figures over them. No other target writes a committed file.
figures:
	test -d $(FIG) || { echo "no $(FIG)/: run make reproduce$(if $(P), CONFIG=$(CONFIG)) first"; exit 2; }
	mkdir -p docs/$(FIG) && cp $(FIG)/*.png docs/$(FIG)/

clean:
	rm -rf data runs results expert-rich headroom  # not lc/ or lc-crowd/: the learning curves' policies take hours
