# C yardstick for excav (independent port of benches/python/reference_loop.py).
CC      ?= gcc
CFLAGS  ?= -O3
NATIVE  ?= -O3 -march=native

all: excav_ref excav_ref_native

# the default (portable x86-64 baseline) build: gcc -O3 -o excav_ref excav_ref.c -lm
excav_ref: excav_ref.c excav_common.h
	$(CC) $(CFLAGS) -o $@ excav_ref.c -lm

# second figure: the host's ISA (FMA contraction, AVX encodings)
excav_ref_native: excav_ref.c excav_common.h
	$(CC) $(NATIVE) -o $@ excav_ref.c -lm

check: excav_ref excav_ref_native
	python3 check.py --bin ./excav_ref
	python3 check.py --bin ./excav_ref_native

time: excav_ref excav_ref_native
	./time.sh

# --- lockstep lanes (excav_lanes.c): W digs, one per SIMD lane ----------------
# W lanes (make excav_lanes_avx2 W=16), or the _wN names below for a fixed W.
# -fno-math-errno (sqrt as an instruction), -fno-trapping-math and
# -fno-thread-jumps change no computed value; without the last two gcc 12
# keeps branches in the step loops and does not vectorise them (README).
W        ?= 8
LANES    ?= -O3 -ffp-contract=off -fno-math-errno -fno-trapping-math -fno-thread-jumps
LANES_SSE2    = $(LANES)
LANES_AVX2    = $(LANES) -mavx2
LANES_AVX2FMA = -O3 -mavx2 -mfma -fno-math-errno -fno-trapping-math -fno-thread-jumps

lanes: excav_lanes_sse2 excav_lanes_avx2 excav_lanes_avx2fma

excav_lanes_sse2: excav_lanes.c FORCE
	$(CC) $(LANES_SSE2) -DW=$(W) -o $@ excav_lanes.c -lm
excav_lanes_avx2: excav_lanes.c FORCE
	$(CC) $(LANES_AVX2) -DW=$(W) -o $@ excav_lanes.c -lm
excav_lanes_avx2fma: excav_lanes.c FORCE
	$(CC) $(LANES_AVX2FMA) -DW=$(W) -o $@ excav_lanes.c -lm
# glibc's scalar sin/cos/atan2/acos/exp left in the loop (-DVMATH=0)
excav_lanes_libm_sse2: excav_lanes.c FORCE
	$(CC) $(LANES_SSE2) -DVMATH=0 -DW=$(W) -o $@ excav_lanes.c -lm
excav_lanes_libm_avx2: excav_lanes.c FORCE
	$(CC) $(LANES_AVX2) -DVMATH=0 -DW=$(W) -o $@ excav_lanes.c -lm

# fixed widths: excav_lanes_sse2_w4, excav_lanes_avx2_w16, ...
excav_lanes_sse2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_SSE2) -DW=$* -o $@ excav_lanes.c -lm
excav_lanes_avx2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_AVX2) -DW=$* -o $@ excav_lanes.c -lm
excav_lanes_avx2fma_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_AVX2FMA) -DW=$* -o $@ excav_lanes.c -lm
excav_lanes_libm_sse2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_SSE2) -DVMATH=0 -DW=$* -o $@ excav_lanes.c -lm
excav_lanes_libm_avx2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_AVX2) -DVMATH=0 -DW=$* -o $@ excav_lanes.c -lm

# the step as fine per-phase loops over all W lanes (-DSPLIT=1|2|3, README),
# with gcc's pre-RA scheduler on (-fschedule-insns -fsched-pressure: it
# interleaves the independent vector iterations of a small loop; it changes
# no computed value). excav_lanes_split_* = SPLIT=2, the fastest here.
SPLITF = -fschedule-insns -fsched-pressure
excav_lanes_split_sse2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_SSE2) $(SPLITF) -DSPLIT=2 -DW=$* -o $@ excav_lanes.c -lm
excav_lanes_split_avx2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_AVX2) $(SPLITF) -DSPLIT=2 -DW=$* -o $@ excav_lanes.c -lm
excav_lanes_split1_sse2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_SSE2) $(SPLITF) -DSPLIT=1 -DW=$* -o $@ excav_lanes.c -lm
excav_lanes_split1_avx2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_AVX2) $(SPLITF) -DSPLIT=1 -DW=$* -o $@ excav_lanes.c -lm
excav_lanes_split3_sse2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_SSE2) $(SPLITF) -DSPLIT=3 -DW=$* -o $@ excav_lanes.c -lm
excav_lanes_split3_avx2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_AVX2) $(SPLITF) -DSPLIT=3 -DW=$* -o $@ excav_lanes.c -lm
# SPLIT=2 without the scheduler flags (for comparison)
excav_lanes_split2ns_sse2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_SSE2) -DSPLIT=2 -DW=$* -o $@ excav_lanes.c -lm
excav_lanes_split2ns_avx2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_AVX2) -DSPLIT=2 -DW=$* -o $@ excav_lanes.c -lm
# #pragma omp simd on the two big step loops (gcc 12: the same binary)
excav_lanes_omp_sse2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_SSE2) -fopenmp-simd -DOMPSIMD=1 -DW=$* -o $@ excav_lanes.c -lm
excav_lanes_omp_avx2_w%: excav_lanes.c excav_common.h
	$(CC) $(LANES_AVX2) -fopenmp-simd -DOMPSIMD=1 -DW=$* -o $@ excav_lanes.c -lm

check_lanes:
	./check_lanes.sh

FORCE:

clean:
	rm -f excav_ref excav_ref_native excav_lanes_sse2 excav_lanes_avx2 excav_lanes_avx2fma \
	  excav_lanes_libm_sse2 excav_lanes_libm_avx2 excav_lanes_*_w*

.PHONY: all check time clean lanes check_lanes FORCE
