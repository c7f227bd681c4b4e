# Decide the modes of a CSV file with C generated from rules/crosswalk.ssc.
#
#   make          generate build/crosswalk.{h,c} with numerla, build build/decide, run it on modes.csv
#   make clean
#
# The generated code needs nothing but a C99 compiler; the flags are the strict ones it is
# tested with. NUMERLA is the numerla command (set PYTHONPATH to use a checkout).
NUMERLA ?= numerla
CC ?= cc
CFLAGS ?= -std=c99 -Wall -Wextra -Werror -pedantic -O2
RULES ?= ../../rules/crosswalk.ssc
MODES ?= modes.csv

all: run

build/crosswalk.c build/crosswalk.h: $(RULES)
	$(NUMERLA) compile $(RULES) --target c -o build

build/decide: decide.c build/crosswalk.c build/crosswalk.h
	$(CC) $(CFLAGS) -Ibuild decide.c build/crosswalk.c -o $@

run: build/decide
	./build/decide $(MODES)

clean:
	rm -rf build

.PHONY: all run clean
