# Out-of-tree build of crazyflie-firmware with the nanompc controller (docs/firmware.md).
#
#   make CRAZYFLIE_BASE=/path/to/crazyflie-firmware cf2_defconfig
#   make CRAZYFLIE_BASE=/path/to/crazyflie-firmware -j2
#   make CRAZYFLIE_BASE=/path/to/crazyflie-firmware cload    # or cfloader flash build/cf2.bin ...
CRAZYFLIE_BASE ?= ../../../../crazyflie-firmware

OOT_CONFIG := $(PWD)/app-config
EXTRA_CFLAGS += -I$(PWD)/../include

include $(CRAZYFLIE_BASE)/tools/make/oot.mk
