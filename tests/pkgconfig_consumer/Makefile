# A consumer that knows magcal only through pkg-config:
#
#   PKG_CONFIG_PATH=<prefix>/lib/pkgconfig make -C <build dir> -f <repo>/tests/pkgconfig_consumer/Makefile
#
# builds consumer_shared (libmagcal.so, found at run time through an rpath
# into the prefix) and consumer_static (libmagcal.a and, from
# `pkg-config --static`, the system libraries in Libs.private), both from
# tests/cmake_consumer/main.c. tests/install.rs runs it.

SRC_DIR := $(dir $(lastword $(MAKEFILE_LIST)))
SRC ?= $(SRC_DIR)../cmake_consumer/main.c
# PKG_CONFIG_PATH may also be given on make's command line.
PKG_CONFIG ?= pkg-config
ifneq ($(origin PKG_CONFIG_PATH),environment)
ifdef PKG_CONFIG_PATH
PKG_CONFIG := PKG_CONFIG_PATH='$(PKG_CONFIG_PATH)' $(PKG_CONFIG)
endif
endif

CC ?= cc
CFLAGS ?= -std=c99 -Wall -Wextra -Werror -pedantic -O1

MAGCAL_CFLAGS := $(shell $(PKG_CONFIG) --cflags magcal)
MAGCAL_LIBS := $(shell $(PKG_CONFIG) --libs magcal)
MAGCAL_LIBDIR := $(shell $(PKG_CONFIG) --variable=libdir magcal)
# Both libmagcal.so and libmagcal.a are in libdir and -lmagcal picks the .so:
# name the archive instead, keep the rest of the static line.
MAGCAL_STATIC_LIBS := $(patsubst -lmagcal,-l:libmagcal.a,$(shell $(PKG_CONFIG) --static --libs magcal))

ifeq ($(strip $(MAGCAL_LIBS)),)
$(error pkg-config knows no magcal: set PKG_CONFIG_PATH=<prefix>/lib/pkgconfig)
endif

all: consumer_shared consumer_static

consumer_shared: $(SRC)
	$(CC) $(CFLAGS) $(MAGCAL_CFLAGS) $< -o $@ $(MAGCAL_LIBS) -Wl,-rpath,$(abspath $(MAGCAL_LIBDIR)) -lm

consumer_static: $(SRC)
	$(CC) $(CFLAGS) $(MAGCAL_CFLAGS) $< -o $@ $(MAGCAL_STATIC_LIBS) -lm

clean:
	rm -f consumer_shared consumer_static

.PHONY: all clean
