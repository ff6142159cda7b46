# impinn: `make` builds every example and benchmark into build/, `make test` runs the suite.
#   make BLAS=openblas ...   route IMPINN_GEMM to OpenBLAS (Debian: libopenblas-dev)
#   make OMP=0 ...           one thread: no -fopenmp (the default uses every core)
#   make run                 the main job: march to t = 100 on the default cloth (4 minutes)
#   make mpi                 the MPI programs into build_mpi/ (mpicc; Debian: libopenmpi-dev)
CC ?= cc
CXX ?= g++
OPT ?= -O2 -march=native
WARN = -Wall -Wextra -pedantic -Werror
CFLAGS_BASE = -std=c99 -D_POSIX_C_SOURCE=200809L $(WARN)
LDLIBS = -lm
TEST_LDLIBS = $(LDLIBS) -pthread  # tests/test_parallel.c runs ranks as threads
ifeq ($(BLAS),openblas)
  BLAS_FLAGS = -DIMPINN_USE_CBLAS $(shell pkg-config --cflags openblas 2>/dev/null)
  LDLIBS += $(shell pkg-config --libs openblas 2>/dev/null || echo -lopenblas)
endif
# Every core by default: OpenMP threads over the PINN's chunk groups, GEMM row blocks and the
# SFEM step (bit-identical at any thread count). OpenBLAS brings its own threads, and running
# them inside OpenMP's would oversubscribe the cores, so BLAS=openblas defaults to OMP=0.
ifeq ($(BLAS),openblas)
  OMP ?= 0
else
  OMP ?= 1
endif
ifeq ($(OMP),1)
  OMP_FLAGS = -fopenmp
endif
CFLAGS = $(CFLAGS_BASE) $(OPT) $(BLAS_FLAGS) $(OMP_FLAGS)

# One build folder per configuration, so switching BLAS= or OMP= always rebuilds: build/ is
# the default (OpenMP), build_serial/ the one-thread build, build_openblas/ OpenBLAS.
B = build$(if $(BLAS),_$(BLAS))$(if $(filter 1,$(OMP)),$(if $(BLAS),_omp),$(if $(BLAS),,_serial))
EXAMPLES = $(patsubst examples/%.c,$(B)/%,$(filter-out %_mpi.c,$(wildcard examples/*.c)))
BENCHES = $(patsubst bench/%.c,$(B)/%,$(filter-out %_mpi.c,$(wildcard bench/*.c)))
HEADER = impinn.h
TEST_SRC = tests/run.c tests/harness.h tests/parallel_common.h $(wildcard tests/test_*.c) $(HEADER) \
           $(B)/flags
TEST_BINS = $(B)/tests/run_float $(B)/tests/run_double $(B)/tests/run_cxx \
            $(B)/tests/run_static $(B)/tests/run_asan $(B)/tests/run_avx2 \
            $(B)/tests/run_portable $(B)/tests/run_omp

.PHONY: all test run clean fuzz mpi FORCE
all: $(EXAMPLES) $(BENCHES)

# $(B)/flags records the compile line: a changed CC, OPT or default rebuilds the folder.
$(B)/flags: FORCE | $(B)
	@echo '$(CC) $(CFLAGS) $(LDLIBS)' | cmp -s - $@ || echo '$(CC) $(CFLAGS) $(LDLIBS)' >$@
FORCE:
$(B)/%: examples/%.c $(wildcard examples/*.h) $(HEADER) $(B)/flags | $(B)
	$(CC) $(CFLAGS) -I. -o $@ $< $(LDLIBS)
$(B)/%: bench/%.c bench/bench_common.h $(wildcard examples/*.h) $(HEADER) $(B)/flags | $(B)
	$(CC) $(CFLAGS) -I. -o $@ $< $(LDLIBS)

$(B)/tests/run_float: $(TEST_SRC) | $(B)/tests
	$(CC) $(CFLAGS) -o $@ tests/run.c $(TEST_LDLIBS)
$(B)/tests/run_double: $(TEST_SRC) | $(B)/tests
	$(CC) $(CFLAGS) -DIMPINN_DOUBLE -o $@ tests/run.c $(TEST_LDLIBS)
$(B)/tests/run_cxx: $(TEST_SRC) | $(B)/tests
	$(CXX) -x c++ -D_POSIX_C_SOURCE=200809L -Wall -Wextra -Werror $(OPT) $(BLAS_FLAGS) $(OMP_FLAGS) -o $@ tests/run.c $(TEST_LDLIBS)
$(B)/tests/run_static: $(TEST_SRC) | $(B)/tests
	$(CC) $(CFLAGS) -DIMPINN_STATIC -DIMPINN_DOUBLE -o $@ tests/run.c $(TEST_LDLIBS)
$(B)/tests/run_avx2: $(TEST_SRC) | $(B)/tests
	$(CC) $(CFLAGS) -mno-avx512f -o $@ tests/run.c $(TEST_LDLIBS)
$(B)/tests/run_portable: $(TEST_SRC) | $(B)/tests  # plain C99: no -march, no OpenMP
	$(CC) $(CFLAGS_BASE) -O2 $(BLAS_FLAGS) -o $@ tests/run.c $(TEST_LDLIBS)
$(B)/tests/run_omp: $(TEST_SRC) | $(B)/tests
	$(CC) $(CFLAGS) -fopenmp -DIMPINN_DOUBLE -o $@ tests/run.c $(TEST_LDLIBS)
$(B)/tests/run_asan: $(TEST_SRC) | $(B)/tests
	$(CC) $(CFLAGS_BASE) -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all $(BLAS_FLAGS) $(OMP_FLAGS) -o $@ tests/run.c $(TEST_LDLIBS)

$(B)/tests/locale_check: tests/locale_check.c tests/harness.h $(HEADER) | $(B)/tests
	$(CC) $(CFLAGS) -o $@ tests/locale_check.c $(LDLIBS)

test: $(TEST_BINS) $(B)/tests/locale_check all
	@mkdir -p build/tests  # scratch files of the suites, whatever the configuration
	@if command -v $(MPICC) >/dev/null 2>&1; then $(MAKE) --no-print-directory mpi; fi
	@IMPINN_BIN=$(B) IMPINN_MPI_BIN=$(MPI_B) sh tests/run_all.sh tests/header_check.sh \
	    $(TEST_BINS) tests/cli.sh tests/locale.sh tests/mpi.sh

run: $(B)/train
	./$(B)/train

# MPI: data-parallel training, the ensemble with ranks, and the equivalence test.
MPICC ?= mpicc
MPI_B = $(B)_mpi
MPI_BINS = $(MPI_B)/train_mpi $(MPI_B)/ensemble $(MPI_B)/bench_allreduce_mpi \
           $(MPI_B)/test_mpi $(MPI_B)/test_mpi_double
mpi: $(MPI_BINS)
$(MPI_B)/train_mpi: examples/train_mpi.c $(wildcard examples/*.h) $(HEADER) $(B)/flags
	@mkdir -p $(MPI_B)
	$(MPICC) $(CFLAGS) -I. -o $@ $< $(LDLIBS)
$(MPI_B)/bench_allreduce_mpi: bench/bench_allreduce_mpi.c
	@mkdir -p $(MPI_B)
	$(MPICC) $(CFLAGS) -o $@ $<
$(MPI_B)/ensemble: examples/ensemble.c $(wildcard examples/*.h) $(HEADER) $(B)/flags
	@mkdir -p $(MPI_B)
	$(MPICC) $(CFLAGS) -DWITH_MPI -I. -o $@ $< $(LDLIBS)
$(MPI_B)/test_mpi: tests/mpi/test_mpi.c tests/harness.h tests/parallel_common.h $(HEADER) $(B)/flags
	@mkdir -p $(MPI_B)
	$(MPICC) $(CFLAGS) -o $@ $< $(LDLIBS)
$(MPI_B)/test_mpi_double: tests/mpi/test_mpi.c tests/harness.h tests/parallel_common.h $(HEADER) $(B)/flags
	@mkdir -p $(MPI_B)
	$(MPICC) $(CFLAGS) -DIMPINN_DOUBLE -o $@ $< $(LDLIBS)

$(B) $(B)/tests:
	mkdir -p $@

clean:
	rm -rf build build_*

# libFuzzer harnesses (clang with its fuzzer runtime; Debian: clang libclang-rt-14-dev).
FUZZ_CC ?= clang
FUZZ_SECONDS ?= 30
FUZZ_FLAGS = -std=c99 -D_POSIX_C_SOURCE=200809L $(WARN) -g -O1 \
             -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
             -fsanitize-coverage-ignorelist=tests/fuzz/coverage_ignore.txt
# Parse-only targets (scene_text, checkpoint_header, observations: 10k+ inputs a second) and
# full-pipeline ones (scene, checkpoint: ~1k); each pair shares its seed corpus.
FUZZ_NAMES = scene_text checkpoint_header observations scene checkpoint
FUZZERS = $(patsubst %,build/fuzz/fuzz_%,$(FUZZ_NAMES))

build/fuzz/fuzz_%: tests/fuzz/fuzz_%.c tests/fuzz/fuzz_common.h tests/fuzz/coverage_ignore.txt $(HEADER)
	@mkdir -p build/fuzz
	$(FUZZ_CC) $(FUZZ_FLAGS) -o $@ $< $(LDLIBS)

fuzz: $(FUZZERS)
	@for f in $(FUZZ_NAMES); do \
	    rm -rf build/fuzz/new_$$f && mkdir -p build/fuzz/new_$$f build/fuzz/crashes && \
	    echo "== fuzz_$$f, $(FUZZ_SECONDS) s" && \
	    if build/fuzz/fuzz_$$f -max_total_time=$(FUZZ_SECONDS) -max_len=8192 -timeout=10 \
	        -rss_limit_mb=2048 -artifact_prefix=build/fuzz/crashes/$$f- -print_final_stats=1 \
	        build/fuzz/new_$$f tests/fuzz/corpus_$${f%_*} >build/fuzz/fuzz_$$f.log 2>&1; then \
	        grep -E '^Done|exec_per_sec' build/fuzz/fuzz_$$f.log; \
	    else tail -n 40 build/fuzz/fuzz_$$f.log; exit 1; fi; \
	done
