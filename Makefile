# LT-CAR FMU and validation harness.
#   make demo   build everything and run the main job (writes out/demo/report.html)
#   make test   build everything and run the test suite (what CI runs)
PYTHON   ?= python3
VENV     := .venv
VPY      := $(VENV)/bin/python
STAMP    := $(VENV)/.installed
FMPY_C    = $(shell $(VPY) -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))")

CC       ?= gcc
WARN     := -Wall -Wextra -Wpedantic -Werror
CFLAGS   := -std=c11 -O2 -fPIC -fvisibility=hidden $(WARN)
SANFLAGS := -std=c11 -O1 -g -fPIC -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all $(WARN)

# the model and the version-neutral instance core, then one front end per FMI version
MODEL_SRC := fmu_src/ltcar_model.c fmu_src/ltcar_integrator.c fmu_src/ltcar_variables.c fmu_src/instance.c
FMI2_SRC  := $(MODEL_SRC) fmu_src/fmi2Functions.c
FMI3_SRC  := $(MODEL_SRC) fmu_src/fmi3Functions.c
MODEL_HDR := $(wildcard fmu_src/*.h)
GEN_HDR   := build/generated/model_variables.h
STAGE     := build/stage
SO        := $(STAGE)/binaries/linux64/ltcar.so
FMU       := build/ltcar.fmu
ASAN_SO   := build/asan/ltcar.so

.PHONY: all venv fmu fmu3 kernels asan asan3 lint test test-c test-c-fmi3 demo bench reference clean

all: fmu kernels

venv: $(STAMP)
# the test and study extras (Dask sweeps, the commonroad reference generator, ruff); `make bench` adds CasADi
$(STAMP): pyproject.toml
	@echo "== creating $(VENV)/ and installing the harness's Python packages into it (first run only; pip names each"
	@echo "   package as it goes; 2 min 12 s with the FMU build on the shared 2-core machine, measured once)"
	$(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --disable-pip-version-check --progress-bar off -e '.[test,dask,reference]'
	touch $@

# the C view of modelDescription.xml: value-reference enum, variable table, GUID
$(GEN_HDR): modelDescription.xml fmu_src/gen_model_variables.py
	@mkdir -p $(dir $@)
	$(PYTHON) fmu_src/gen_model_variables.py $< $@

$(SO): $(FMI2_SRC) $(MODEL_HDR) $(GEN_HDR) $(STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -shared -I$(FMPY_C) -Ibuild/generated -Ifmu_src $(FMI2_SRC) -o $@ -lm

fmu: $(FMU)
$(FMU): $(SO) modelDescription.xml
	rm -rf $(STAGE)/sources && mkdir -p $(STAGE)/sources
	cp $(FMI2_SRC) $(MODEL_HDR) $(GEN_HDR) $(STAGE)/sources/
	cp modelDescription.xml $(STAGE)/
	rm -f $@ && cd $(STAGE) && ../../$(VPY) -m zipfile -c ../ltcar.fmu modelDescription.xml binaries sources

# C kernels of the harness: inner loops calling an FMU's FMI functions (loaded with ctypes from
# harness/_lib/, shipped as package data; harness/kernels.py refuses to run without them)
KERNEL_DIR := harness/_lib
KERNELS    := $(KERNEL_DIR)/pronto_fmi_kernels.so $(KERNEL_DIR)/fmi_replay.so $(KERNEL_DIR)/path_kernel.so
KERNEL_CC  := $(CC) -std=c11 -O2 -fPIC -shared $(WARN)

$(KERNEL_DIR)/pronto_fmi_kernels.so: harness/pronto/_fmi_kernels.c
	@mkdir -p $(dir $@)
	$(KERNEL_CC) $< -o $@ -lm

$(KERNEL_DIR)/fmi_replay.so: harness/fmi/replay.c
	@mkdir -p $(dir $@)
	$(KERNEL_CC) $< -o $@ -lm

$(KERNEL_DIR)/path_kernel.so: harness/path_kernel.c
	@mkdir -p $(dir $@)
	$(KERNEL_CC) $< -o $@ -lm

kernels: $(KERNELS)

# FMI 3.0 FMU: the same model and core behind the FMI 3.0 front end (built with hidden visibility, so only
# the fmi3* functions are exported). Its modelDescription.xml, sources/buildDescription.xml (listing
# FMI3_SRC) and the front end's header are generated from modelDescription.xml.
FMU3       := build/ltcar-fmi3.fmu
STAGE3     := build/stage3
GEN3_DIR   := build/fmi3
GEN3_STAMP := $(GEN3_DIR)/.generated
GEN3_HDR   := build/generated/fmi3_variables.h
SO3        := $(STAGE3)/binaries/x86_64-linux/ltcar.so

$(GEN3_STAMP): modelDescription.xml fmu_src/gen_fmi3_description.py Makefile
	@mkdir -p $(GEN3_DIR) build/generated
	$(PYTHON) fmu_src/gen_fmi3_description.py modelDescription.xml $(GEN3_DIR)/modelDescription.xml \
	  $(GEN3_DIR)/buildDescription.xml $(GEN3_HDR) $(notdir $(FMI3_SRC))
	touch $@

$(SO3): $(FMI3_SRC) $(MODEL_HDR) $(GEN_HDR) $(GEN3_STAMP) $(STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -shared -I$(FMPY_C) -Ibuild/generated -Ifmu_src $(FMI3_SRC) -o $@ -lm

fmu3: $(FMU3)
$(FMU3): $(SO3) $(GEN3_STAMP)
	rm -rf $(STAGE3)/sources && mkdir -p $(STAGE3)/sources
	cp $(FMI3_SRC) $(MODEL_HDR) $(GEN_HDR) $(GEN3_HDR) $(GEN3_DIR)/buildDescription.xml $(STAGE3)/sources/
	cp $(GEN3_DIR)/modelDescription.xml $(STAGE3)/
	rm -f $@ && cd $(STAGE3) && ../../$(VPY) -m zipfile -c ../ltcar-fmi3.fmu modelDescription.xml binaries sources

# sanitizer builds of the same sources, used by the C FMI call tests
asan: $(ASAN_SO)
$(ASAN_SO): $(FMI2_SRC) $(MODEL_HDR) $(GEN_HDR) $(STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(SANFLAGS) -shared -I$(FMPY_C) -Ibuild/generated -Ifmu_src $(FMI2_SRC) -o $@ -lm

ASAN3_SO := build/asan3/ltcar.so
asan3: $(ASAN3_SO)
$(ASAN3_SO): $(FMI3_SRC) $(MODEL_HDR) $(GEN_HDR) $(GEN3_STAMP) $(STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(SANFLAGS) -shared -I$(FMPY_C) -Ibuild/generated -Ifmu_src $(FMI3_SRC) -o $@ -lm

# C FMI call tests: an independent dlopen importer (tests/c/). The sanitizer driver runs everything
# (threads with a reduced step count); the optimized thread driver runs 8 x 10^5 steps on the plain build.
CTEST_COMMON := tests/c/importer.c tests/c/check.c tests/c/suite.c
CTEST_SRC    := $(CTEST_COMMON) tests/c/fmi_call_test.c tests/c/fmi_robust.c tests/c/fmi_state_test.c tests/c/fmi_thread_test.c
CTEST_HDR    := $(wildcard tests/c/*.h)
ASAN_RUN     := ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1

build/asan/fmi_call_test: $(CTEST_SRC) $(CTEST_HDR) $(ASAN_SO)
	$(CC) $(SANFLAGS) -I$(FMPY_C) $(CTEST_SRC) -o $@ -ldl -lm -lpthread

build/fmi_thread_test: $(CTEST_COMMON) tests/c/fmi_thread_test.c $(CTEST_HDR) $(SO)
	$(CC) -std=c11 -O2 $(WARN) -DTHREAD_TEST_MAIN -I$(FMPY_C) $(CTEST_COMMON) tests/c/fmi_thread_test.c -o $@ -ldl -lm -lpthread

# FMI 3.0 bad calls (tests/c/fmi3_bad_calls.c) against the sanitizer build of the FMI 3.0 binary; the
# instantiation token and value references come from the generated FMI 3.0 modelDescription.xml
build/asan3/fmi3_bad_calls: tests/c/fmi3_bad_calls.c $(STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(SANFLAGS) -I$(FMPY_C) $< -o $@ -ldl -lm

test-c-fmi3: $(ASAN3_SO) build/asan3/fmi3_bad_calls $(GEN3_STAMP)
	set -- $$($(PYTHON) tests/c/fmi3_description_args.py $(GEN3_DIR)/modelDescription.xml time v_x delta variant \
	  'der(v_x)') && $(ASAN_RUN) ./build/asan3/fmi3_bad_calls $(ASAN3_SO) "$$@"

# second directional derivatives (ltcar_fmi2GetSecondDirectionalDerivative) against differences of exact first ones
build/asan/second_derivative_test: tests/c/second_derivative_test.c tests/c/importer.c tests/c/check.c $(CTEST_HDR) $(ASAN_SO)
	$(CC) $(SANFLAGS) -I$(FMPY_C) tests/c/second_derivative_test.c tests/c/importer.c tests/c/check.c -o $@ -ldl -lm

# vector directional derivatives with parameter seeds (ltcar_fmi2GetVectorDirectionalDerivative) against differences
build/asan/vector_derivative_test: tests/c/vector_derivative_test.c tests/c/importer.c tests/c/check.c $(CTEST_HDR) $(ASAN_SO)
	$(CC) $(SANFLAGS) -I$(FMPY_C) tests/c/vector_derivative_test.c tests/c/importer.c tests/c/check.c -o $@ -ldl -lm

test-c: build/asan/fmi_call_test build/fmi_thread_test test-c-fmi3 build/asan/second_derivative_test \
        build/asan/vector_derivative_test
	$(ASAN_RUN) ./build/asan/second_derivative_test $(ASAN_SO) modelDescription.xml
	$(ASAN_RUN) ./build/asan/vector_derivative_test $(ASAN_SO) modelDescription.xml
	./build/fmi_thread_test $(SO) modelDescription.xml 100000 8
	$(ASAN_RUN) ./build/asan/fmi_call_test $(ASAN_SO) modelDescription.xml --save build/asan/xproc_state.bin
	$(ASAN_RUN) ./build/asan/fmi_call_test $(ASAN_SO) modelDescription.xml --restore build/asan/xproc_state.bin
	$(ASAN_RUN) ./build/asan/fmi_call_test $(ASAN_SO) modelDescription.xml

lint: $(STAMP)
	$(VPY) -m ruff check harness tests benchmarks fmu_src

test: lint $(FMU) $(FMU3) $(KERNELS) test-c
	$(VPY) -m pytest -q

demo: $(FMU) $(KERNELS)
	$(VPY) -m harness demo --out out/demo

# C micro-benchmark: the model compiled from the same sources, and the FMU binary called from C
BENCH_C := build/bench/bench_derivative
$(BENCH_C): benchmarks/bench_derivative.c benchmarks/bench_fmi_common.h fmu_src/ltcar_model.c $(MODEL_HDR) $(GEN_HDR) $(STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(filter-out -fPIC -fvisibility=hidden,$(CFLAGS)) -I$(FMPY_C) -Ibuild/generated -Ifmu_src \
	  benchmarks/bench_derivative.c fmu_src/ltcar_model.c -o $@ -ldl -lm

# the derivatives PRONTO needs at one RK4 stage point: first-order calls against the second-order entry point
BENCH_STAGE := build/bench/bench_stage_derivatives
$(BENCH_STAGE): benchmarks/bench_stage_derivatives.c benchmarks/bench_fmi_common.h $(GEN_HDR) $(STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(filter-out -fPIC -fvisibility=hidden,$(CFLAGS)) -I$(FMPY_C) -Ibuild/generated -Ifmu_src \
	  benchmarks/bench_stage_derivatives.c -o $@ -ldl -lm

bench: $(FMU) $(KERNELS) $(BENCH_C) $(BENCH_STAGE)
	$(VPY) -m pip install --disable-pip-version-check --progress-bar off -e '.[bench]'
	$(VPY) benchmarks/bench_fmu.py --c-bench $(BENCH_C)
	$(BENCH_STAGE) $(SO)

# regenerate every reference trace (commonroad MB + driver) and refit the matching LT-CAR car
reference: $(FMU)
	$(VPY) -m harness reference --all
	$(VPY) -m harness fit-tires

clean:
	rm -rf build out $(KERNEL_DIR)
