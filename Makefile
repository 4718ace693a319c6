# make demo | make test | make bench — each creates .venv and installs what it needs when missing.
# demo installs amble alone; test and bench also install the test tools (bench_serve drives the API with httpx).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
BASE := $(VENV)/.installed-py311
TOOLS := $(VENV)/.installed-py311-test

# A .venv left behind by another Python (say 3.12) would fail the same way forever: make it anew.
VENV_PY := $(shell [ -x $(BIN)/python ] && $(BIN)/python -c 'import sys; print("%d.%d" % sys.version_info[:2])')
ifneq ($(VENV_PY),)
ifneq ($(VENV_PY),3.11)
$(info make: $(VENV) was made with Python $(VENV_PY); amble needs Python 3.11, so $(VENV) is made anew)
$(shell rm -rf $(VENV))
endif
endif

.PHONY: demo test bench pictures clean

$(BASE): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || { echo "make: amble needs Python 3.11;" \
		"$(PYTHON) is $$($(PYTHON) -V 2>&1). Install python3.11, or run make PYTHON=/path/to/python3.11"; exit 2; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e .
	$(BIN)/python -m pip install --quiet --no-deps "$$($(BIN)/python -c 'import tomllib; \
		print(*tomllib.load(open("pyproject.toml", "rb"))["project"]["optional-dependencies"]["crowd"])')"
	touch $(BASE)

$(TOOLS): $(BASE)
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(TOOLS)

demo: $(BASE)
	$(BIN)/amble run --scene sidewalk --agents 6 --agent happy,sad,neutral,worried,angry,speaker --seconds 20 \
		--seed 1 --render out/sidewalk.mp4 --trace out/sidewalk.jsonl --joints out/sidewalk.npz \
		--plot out/keyframes.png --bvh out/speaker.bvh --view-agent 5
	$(BIN)/amble report out/sidewalk.jsonl --timeline out/timeline.png --show-agents 0,1,3,5  # happy, sad, worried, speaker
	@echo "demo outputs: out/sidewalk.mp4 (video) out/keyframes.png out/timeline.png" \
		"out/sidewalk.jsonl (trace) out/sidewalk.npz (joints) out/speaker.bvh"

test: $(TOOLS)
	$(BIN)/python -m pytest -q

bench: $(TOOLS)
	$(BIN)/amble bench

# The README's pictures: the demo's key frames and timeline, a frame of its video at 10 s, the 10-minute walk,
# and the web panel as its browser test sees it (needs Chromium: apt-get install chromium).
pictures: demo $(TOOLS)
	cp out/keyframes.png out/timeline.png docs/
	$(BIN)/python -m pytest -q -n0 tests/serve/test_panel.py -k slider
	cp out/test-artifacts/panel.png docs/panel.png
	$(BIN)/python -c "import imageio.v3 as iio; fps = iio.immeta('out/sidewalk.mp4')['fps']; \
	iio.imwrite('docs/sidewalk.png', iio.imread('out/sidewalk.mp4', index=int(10 * fps)))"
	$(BIN)/python bench/bench_walk.py --png docs/walk_10min.png

clean:
	rm -rf $(VENV) out build dist
