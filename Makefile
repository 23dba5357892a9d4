# Drape: `make demo` and `make test` set everything up on a fresh Debian 12 machine.
SHELL := /bin/bash
.DEFAULT_GOAL := build

PYTHON ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
BUILD := build
JOBS ?= 2
EXAMPLE := examples/drape-example.glb
TRAINED := examples/drape-trained.glb
AVATAR := examples/drape-avatar.glb
APT_PACKAGES := g++ cmake make python3-dev python3-venv libeigen3-dev pybind11-dev libtinygltf-dev nlohmann-json3-dev libopenimageio-dev pkg-config \
                libgtest-dev libgmock-dev libbenchmark-dev libopenblas-dev libembree-dev blender python3-numpy xvfb xauth \
                qemu-user g++-aarch64-linux-gnu nodejs
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

ADDON_ZIP := $(BUILD)/drape-blender.zip

.PHONY: build test test-cpp test-cpp-paths check-arm64 test-python demo bench deps clean install-addon screenshots \
        example-avatar avatar-evaluation example-captures example-trained mocap-captures dynamics-evaluation

deps: $(BUILD)/.apt-stamp $(VENV)/.stamp $(VENV)/bin/drape

# Installs only the Debian packages that are missing.
$(BUILD)/.apt-stamp: Makefile
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  export DEBIAN_FRONTEND=noninteractive; \
	  $(SUDO) apt-get install -y --no-install-recommends $$missing || \
	  { $(SUDO) apt-get update && $(SUDO) apt-get install -y --no-install-recommends $$missing; }; \
	fi
	@mkdir -p $(BUILD) && touch $@

# The virtual environment with the pinned packages; a .pth puts python/ (the drape package) on its path.
$(VENV)/.stamp: requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	echo "$(CURDIR)/python" > "$$($(VPY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/drape.pth"
	touch $@

# The `drape` command in the environment (what pip would make of pyproject's [project.scripts]).
$(VENV)/bin/drape: $(VENV)/.stamp
	printf '#!%s\nimport sys\nfrom drape.cli import main\nif __name__ == "__main__":\n    sys.exit(main())\n' "$(CURDIR)/$(VPY)" > $@
	chmod +x $@

build: deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DPython_EXECUTABLE=$(CURDIR)/$(VPY) > $(BUILD)/cmake.log || { cat $(BUILD)/cmake.log; exit 1; }
	cmake --build $(BUILD) -j$(JOBS)
	$(MAKE) --no-print-directory $(EXAMPLE)
	$(VPY) addon/package.py $(ADDON_ZIP)

# Installs and enables the add-on in the user's Debian Blender profile.
install-addon: build
	blender -b --python-expr "import bpy; bpy.ops.preferences.addon_install(filepath='$(CURDIR)/$(ADDON_ZIP)', overwrite=True); bpy.ops.preferences.addon_enable(module='drape_blender'); bpy.ops.wm.save_userpref()"

$(EXAMPLE): python/drape/example_model.py python/drape/models/dynamics.py python/drape/procedural.py python/drape/character.py \
          core/src/io/avatar_file.cpp core/src/io/glb.cpp core/src/io/rig_format.cpp
	$(VPY) -m drape example-model --out $@

test: build test-cpp test-cpp-paths check-arm64 test-python

test-cpp:
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS)

# The C++ tests again with each lower instruction-set path this CPU has forced for the whole run
# (the parity tests also force every path themselves). The build itself targets x86-64-v2 and
# picks its kernels at run time; tests/python/test_cpu_emulation.py runs its zip on emulated
# older CPUs.
test-cpp-paths: build
	@for isa in $$($(VPY) -c 'from drape import _core; print(*_core.system()["cpu_paths"][:-1])'); do \
	  echo "C++ tests with DRAPE_ISA=$$isa"; DRAPE_ISA=$$isa $(BUILD)/tests/cpp/drape_tests --gtest_brief=1 || exit 1; done

# The core compiles for arm64 (its kernels' portable path there is NEON-wide): every source but
# the x86-only AMX kernel, with Debian's cross compiler and this machine's library headers. A
# compile check: arm64 libraries to link against are not installed here.
ARM64_FLAGS := -std=c++20 -O2 -Wall -Wextra -Werror -Wno-maybe-uninitialized -Icore/include -Icore/src \
               -I/usr/include/eigen3 -idirafter /usr/include -idirafter /usr/include/x86_64-linux-gnu \
               -DDRAPE_VERSION='"check"' -DDRAPE_BUILD_ARCH='""' -DDRAPE_KERNEL_NS=kernel_portable
check-arm64: deps
	@ls core/src/*/*.cpp | grep -v dense_amx | xargs -P $(JOBS) -I{} aarch64-linux-gnu-g++ $(ARM64_FLAGS) -c -o /dev/null {}
	@echo "the core compiles for arm64"

test-python:
	$(VPY) -m pytest -q tests/python

# The demo runs the committed trained example (examples/drape-trained.glb); `make example-trained`
# remakes it from fresh captures (about 25 minutes on 2 cores: thirteen captures, then training).
demo: build
	@[ -f $(TRAINED) ] || $(MAKE) --no-print-directory example-trained
	$(VPY) -m drape demo --model $(TRAINED) --out $(BUILD)/demo

example-captures: build
	$(VPY) -c "from drape.example_model import example_captures; example_captures('$(BUILD)/example-captures', '$(CURDIR)/$(EXAMPLE)')"

example-trained: build
	rm -rf $(BUILD)/example-captures  # captures of an older studio or library must not be reused
	$(VPY) -m drape example-model --trained --out $(TRAINED) --work $(BUILD)/example-captures

# The add-on pictures in docs/images: screenshots taken in Debian's Blender under a virtual X
# server (the viewport's one also prints its redraw times), and renders of retargeted clips from
# the bpy module.
SHARED_DATA := $(CURDIR)/../shared/data
screenshots: build
	xvfb-run -a -s "-screen 0 1600x900x24" blender --factory-startup --enable-event-simulate --python docs/make_screenshots.py -- \
	  '{"zip": "$(CURDIR)/$(ADDON_ZIP)", "example": "$(CURDIR)/$(EXAMPLE)", "clip": "$(SHARED_DATA)/mocap/cmu_16_27_walk_turn.bvh", "out": "$(CURDIR)/docs/images"}'
	$(VPY) docs/make_motion_sheet.py -- \
	  '{"zip": "$(CURDIR)/$(ADDON_ZIP)", "example": "$(CURDIR)/$(EXAMPLE)", "mocap": "$(SHARED_DATA)/mocap", "rigs": "$(SHARED_DATA)/rigs", "out": "$(CURDIR)/docs/images"}'
	$(VPY) docs/make_follow_sheet.py -- \
	  '{"zip": "$(CURDIR)/$(ADDON_ZIP)", "avatar": "$(CURDIR)/$(AVATAR)", "rig": "$(SHARED_DATA)/rigs/quaternius_witch.glb", "clip": "$(SHARED_DATA)/mocap/cmu_16_27_walk_turn.bvh", "out": "$(CURDIR)/docs/images"}'
	$(VPY) -c "import drape; from drape import procedural; drape.write_bvh('$(BUILD)/walk.bvh', procedural.walk_turn_stop())"
	PYTHONPATH=tests/blender xvfb-run -a -s "-screen 0 1280x800x24" blender --factory-startup --python-exit-code 1 \
	  --python tests/blender/check_viewport.py -- \
	  '{"zip": "$(CURDIR)/$(ADDON_ZIP)", "avatar": "$(CURDIR)/$(AVATAR)", "motion": "$(CURDIR)/$(BUILD)/walk.bvh", "out": "$(CURDIR)/docs/images"}'

# The committed Gaussian avatar, remade from scratch (about an hour on 2 cores: two captures for
# appearance and the trained example's captures of the motion library, then the dynamics on
# both and the avatar on the two).
AVATAR_WORK := $(BUILD)/avatar-captures
example-avatar: build
	$(VPY) -m drape example-model --avatar --out $(AVATAR) --work $(AVATAR_WORK)

# docs/avatar-evaluation.md: the shipped avatar against the pose-only baseline on the held-out
# motion and cameras (the baseline is trained here, on the avatar's own captures).
avatar-evaluation: build
	$(VPY) -m drape example-model --avatar-evaluation --out docs/avatar-evaluation.md --work $(AVATAR_WORK)

# The default character in its skirt performing each CMU clip (the dynamics' test set: the
# garment's truth for cross-driving), captured as the trained example's captures are.
MOCAP_CLIPS := $(sort $(wildcard $(SHARED_DATA)/mocap/cmu_*.bvh))
MOCAP_CAPTURES := $(patsubst $(SHARED_DATA)/mocap/%.bvh,$(BUILD)/mocap-captures/%/meta.json,$(MOCAP_CLIPS))
$(BUILD)/mocap-captures/%/meta.json: $(SHARED_DATA)/mocap/%.bvh | build
	rm -rf $(@D)
	$(VPY) -m drape capture --out $(@D) --motion $< --cameras 1 --resolution 128 --samples 16 --character $(CURDIR)/$(EXAMPLE)
mocap-captures: $(MOCAP_CAPTURES)

# docs/dynamics-evaluation.md: the trained example on its captures' held-out parts, the CMU
# clips with and without the garment's truth, stability and gains (under 30 minutes).
dynamics-evaluation: example-captures mocap-captures
	$(VPY) -m drape evaluate-dynamics $(TRAINED) $(addprefix $(BUILD)/example-captures/,$(shell $(VPY) -c \
	  "from drape.example_model import TRAINING_MOTIONS; print(*TRAINING_MOTIONS)")) \
	  --clips $(MOCAP_CLIPS:$(CURDIR)/%=%) --mocap-captures $(dir $(MOCAP_CAPTURES)) --out docs/dynamics-evaluation.md

bench: build
	$(VPY) -m drape bench dynamics

clean:
	rm -rf $(BUILD) python/drape/_core*.so python/drape/_image*.so $(EXAMPLE)
