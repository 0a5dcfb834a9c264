# Two set-up commands for a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# Keep any ROS 2 traffic of tests and demos on loopback, on a domain of our own.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= 42

.PHONY: venv test demo lint clean ablation compare-prediction

venv: $(STAMP)

$(STAMP): setup.py
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# The CPU wheel of torch first: a plain `torch` requirement would pull a CUDA build.
	$(PY) -m pip install -q torch==2.13.0
	# fast: onnx, onnxruntime, openvino for radar_diffusion_ros.runtime.backends (optional at run time);
	# lab: what training, simulation and evaluation add to the runtime's dependencies.
	$(PY) -m pip install -q -e '.[ros,dev,fast,lab]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q -x --durations=15 test

lint: $(STAMP)
	$(VENV)/bin/ruff check radar_diffusion_ros test launch
	$(VENV)/bin/ruff format --check radar_diffusion_ros test launch

# Real frames in the demo's report when the Astyx HiRes2019 data is on this machine (frames
# 300-399: a validation block; 400-545 are the reserved test set and never used here).
ASTYX ?= data/astyx/dataset_astyx_hires2019
demo: $(STAMP)
	$(VENV)/bin/radar-diffusion demo --out demo_output \
	  $(if $(wildcard $(ASTYX)/dataset.json),--real '$(ASTYX)#300:400')

# Table III models (config/train_ablation.yaml; needs data/sim, see models/README.md), then
# export each: a reduced CPU budget, 500 iterations from the shipped run's checkpoint.
ABLATIONS := reference: original:--set~loss.objective=original w2:--set~loss.w=2.0 \
             w4:--set~loss.w=4.0 frames1:--set~bev.num_frames=1 frames3:--set~bev.num_frames=3
ablation: $(STAMP)
	@for a in $(ABLATIONS); do name=$${a%%:*}; opts=$$(echo "$${a#*:}" | tr '~' ' '); \
	  $(VENV)/bin/radar-diffusion train --config config/train_ablation.yaml $$opts \
	    --set train.out_dir=runs/ablation/$$name --set train.threads=1 --no-progress --resume && \
	  $(VENV)/bin/radar-diffusion export runs/ablation/$$name/last.pt runs/ablation/$$name.ts \
	    --steps 1 --threshold 10 || exit 1; done

# Output parameterisation at one budget (config/compare_prediction.yaml).
compare-prediction: $(STAMP)
	@for p in noise x0 v; do \
	  $(VENV)/bin/radar-diffusion train --config config/compare_prediction.yaml --no-progress \
	    --set model.prediction=$$p --set train.out_dir=runs/prediction/$$p --resume && \
	  $(VENV)/bin/radar-diffusion export runs/prediction/$$p/last.pt runs/prediction/$$p.ts \
	    --steps 1 --threshold 10 || exit 1; done

clean:
	rm -rf demo_output build install log .pytest_cache
