# C yardstick for excav (independent port of benches/python/reference_loop.py).
CC      ?= gcc
CFLAGS  ?= -O3
NATIVE  ?= -O3 -march=native

all: excav_ref excav_ref_native

# the default (portable x86-64 baseline) build: gcc -O3 -o excav_ref excav_ref.c -lm
excav_ref: excav_ref.c
	$(CC) $(CFLAGS) -o $@ excav_ref.c -lm

# second figure: the host's ISA (FMA contraction, AVX encodings)
excav_ref_native: excav_ref.c
	$(CC) $(NATIVE) -o $@ excav_ref.c -lm

check: excav_ref excav_ref_native
	python3 check.py --bin ./excav_ref
	python3 check.py --bin ./excav_ref_native

time: excav_ref excav_ref_native
	./time.sh

clean:
	rm -f excav_ref excav_ref_native

.PHONY: all check time clean
