# Build the C example against the library built by `cargo build --release` (run from here).
ROOT ?= ../..
LIB  ?= $(ROOT)/target/release
CFLAGS ?= -std=c99 -Wall -Wextra -pedantic -O2

karman_c_example: main.c $(ROOT)/include/karman.h
	$(CC) $(CFLAGS) -I$(ROOT)/include main.c -o $@ -L$(LIB) -lkarman -lm -Wl,-rpath,$(abspath $(LIB))

run: karman_c_example
	./karman_c_example $(ROOT)/fmu/resources/small.toml

clean:
	rm -f karman_c_example

.PHONY: run clean
