# AROA rover firmware: AVR build with Debian's avr-gcc and Arduino core, host tests, simavr harness.
#
#   make            build build/aroa_rover.elf and .hex, print flash and RAM use
#   make size       the same sizes again
#   make host-test  the firmware logic compiled with g++ and its tests run
#   make simavr     the simulator harness build/simavr/aroa_sim (needs libsimavr-dev)
#   make arduino-mk the same sketch built by arduino-mk (aroa_rover/Makefile)
#   make AVR_WDT=1  the AVR's own watchdog on (250 ms), for Optiboot boards only: build/wdt/
#   make clean

ARDUINO_DIR ?= /usr/share/arduino
CORE_DIR := $(ARDUINO_DIR)/hardware/arduino/avr
MCU := atmega328p
F_CPU := 16000000L
BUILD := build
SKETCH := aroa_rover

CC := avr-gcc
CXX := avr-g++
OBJCOPY := avr-objcopy
SIZE := avr-size

LIB_DIRS := $(CORE_DIR)/libraries/Wire/src $(CORE_DIR)/libraries/Wire/src/utility \
            $(CORE_DIR)/libraries/SoftwareSerial/src
INCLUDES := -I$(CORE_DIR)/cores/arduino -I$(CORE_DIR)/variants/standard $(addprefix -I,$(LIB_DIRS)) -I$(SKETCH)
# The RoboClaw replies with at most 7 bytes: a 16-byte SoftwareSerial buffer instead of 64.
DEFS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10807 -DARDUINO_AVR_DUEMILANOVE -DARDUINO_ARCH_AVR \
        -D_SS_MAX_RX_BUFF=16
ifeq ($(AVR_WDT),1)
BUILD := build/wdt
DEFS += -DAROA_AVR_WDT
endif
CFLAGS := -Os -g -Wall -flto -mcall-prologues -ffunction-sections -fdata-sections -std=gnu11 $(DEFS) $(INCLUDES)
# Debian's core needs DECIMAL_DIG for C++ (avr-libc's float.h only defines it for C).
CXXFLAGS := -Os -g -Wall -flto -mcall-prologues -ffunction-sections -fdata-sections -std=gnu++11 -fno-exceptions \
            -fno-threadsafe-statics -fpermissive -Wno-error=narrowing -DDECIMAL_DIG=__DECIMAL_DIG__ \
            $(DEFS) $(INCLUDES)
LDFLAGS := -mmcu=$(MCU) -Os -flto -mcall-prologues -Wl,--gc-sections

CORE_C := $(wildcard $(CORE_DIR)/cores/arduino/*.c)
CORE_CPP := $(wildcard $(CORE_DIR)/cores/arduino/*.cpp)
CORE_S := $(wildcard $(CORE_DIR)/cores/arduino/*.S)
LIB_C := $(CORE_DIR)/libraries/Wire/src/utility/twi.c
LIB_CPP := $(CORE_DIR)/libraries/Wire/src/Wire.cpp $(CORE_DIR)/libraries/SoftwareSerial/src/SoftwareSerial.cpp
LOGIC := $(wildcard $(SKETCH)/*.cpp)
HEADERS := $(wildcard $(SKETCH)/*.h)

CORE_OBJ := $(patsubst $(CORE_DIR)/%,$(BUILD)/core/%.o,$(CORE_C) $(CORE_CPP) $(CORE_S) $(LIB_C) $(LIB_CPP))
SKETCH_OBJ := $(patsubst $(SKETCH)/%.cpp,$(BUILD)/sketch/%.o,$(LOGIC)) $(BUILD)/sketch/$(SKETCH).ino.o

ELF := $(BUILD)/$(SKETCH).elf

.PHONY: all size host-test simavr arduino-mk clean
all: $(BUILD)/$(SKETCH).hex size

$(BUILD)/core/%.c.o: $(CORE_DIR)/%.c
	@mkdir -p $(dir $@)
	@echo '  CC   $(notdir $<)'; $(CC) $(CFLAGS) -c $< -o $@
$(BUILD)/core/%.cpp.o: $(CORE_DIR)/%.cpp
	@mkdir -p $(dir $@)
	@echo '  CXX  $(notdir $<)'; $(CXX) $(CXXFLAGS) -c $< -o $@
$(BUILD)/core/%.S.o: $(CORE_DIR)/%.S
	@mkdir -p $(dir $@)
	@echo '  AS   $(notdir $<)'; $(CC) $(CFLAGS) -x assembler-with-cpp -c $< -o $@
$(BUILD)/core.a: $(CORE_OBJ)
	@echo '  AR   $(notdir $@)'; rm -f $@ && avr-gcc-ar rcs $@ $^

# The .ino is C++ once Arduino.h is put in front of it, as the IDE does.
$(BUILD)/sketch/$(SKETCH).ino.cpp: $(SKETCH)/$(SKETCH).ino
	@mkdir -p $(dir $@)
	@{ echo '#include <Arduino.h>'; echo '#line 1 "$<"'; cat $<; } > $@
$(BUILD)/sketch/$(SKETCH).ino.o: $(BUILD)/sketch/$(SKETCH).ino.cpp $(HEADERS)
	@echo '  CXX  $(notdir $<)'; $(CXX) $(CXXFLAGS) -c $< -o $@
$(BUILD)/sketch/%.o: $(SKETCH)/%.cpp $(HEADERS)
	@mkdir -p $(dir $@)
	@echo '  CXX  $(notdir $<)'; $(CXX) $(CXXFLAGS) -c $< -o $@

$(ELF): $(SKETCH_OBJ) $(BUILD)/core.a
	@echo '  LD   $(notdir $@)'; $(CC) $(LDFLAGS) $(SKETCH_OBJ) $(BUILD)/core.a -lm -o $@
$(BUILD)/$(SKETCH).hex: $(ELF)
	@$(OBJCOPY) -O ihex -R .eeprom $< $@

# Flash = .text + .data; RAM = .data + .bss + .noinit (the stack comes on top of that).
size: $(ELF)
	@$(SIZE) -A $(ELF) | awk '/^\.text/{t=$$2} /^\.data/{d=$$2} /^\.bss/{b=$$2} /^\.noinit/{n=$$2} \
	END { f=t+d; r=d+b+n; \
	printf "Flash: %6d bytes of 32768 (%.1f%%), budget 16384 (50%%)\n", f, 100*f/32768; \
	printf "RAM:   %6d bytes of  2048 (%.1f%%), budget   819 (40%%)\n", r, 100*r/2048; \
	if (f > 16384 || r > 819) { print "OVER BUDGET"; exit 1 } }'

# --- host tests: the logic with g++ -------------------------------------------------------------
HOST_CXX ?= g++
HOST_BIN := $(BUILD)/host/test_logic
$(HOST_BIN): $(LOGIC) $(HEADERS) test/test_logic.cpp
	@mkdir -p $(dir $@)
	@echo '  HOST $(notdir $@)'; $(HOST_CXX) -std=gnu++11 -O1 -g -Wall -Wextra -I$(SKETCH) test/test_logic.cpp $(LOGIC) -o $@ -lm
host-test: $(HOST_BIN) $(BUILD)/host/decode_stdin $(BUILD)/host/bias_stdin
	@./$(HOST_BIN)
# The firmware's decoder as a filter, for the cross-check against the Python codec
$(BUILD)/host/decode_stdin: test/decode_stdin.cpp $(SKETCH)/link_codec.cpp $(SKETCH)/crc32c.cpp $(HEADERS)
	@mkdir -p $(dir $@)
	@echo '  HOST $(notdir $@)'; $(HOST_CXX) -std=gnu++11 -O1 -Wall -I$(SKETCH) $< $(SKETCH)/link_codec.cpp $(SKETCH)/crc32c.cpp -o $@

# The firmware's gyro bias filter as a filter, for the check against the simulator's model
$(BUILD)/host/bias_stdin: test/bias_stdin.cpp $(HEADERS)
	@mkdir -p $(dir $@)
	@echo '  HOST $(notdir $@)'; $(HOST_CXX) -std=gnu++11 -O1 -Wall -I$(SKETCH) $< -o $@

# --- simavr harness ---------------------------------------------------------------------------
SIM_BIN := $(BUILD)/simavr/aroa_sim
$(SIM_BIN): simavr/aroa_sim.c
	@mkdir -p $(dir $@)
	@echo '  SIM  $(notdir $@)'; cc -O2 -Wall -I/usr/include/simavr $< -o $@ -lsimavrparts -lsimavr -lpthread -lutil
simavr: $(SIM_BIN) $(ELF)

arduino-mk:
	$(MAKE) -C $(SKETCH) all size

clean:
	rm -rf $(BUILD)
