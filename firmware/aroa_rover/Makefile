# arduino-mk build of the same sketch (Debian package arduino-mk):  make -C firmware/aroa_rover
# The main build and the tests use firmware/Makefile; this one shows the sketch also builds the
# way Arduino users build from the command line. Objects go to firmware/build/arduino-mk.
ARDUINO_DIR = /usr/share/arduino
BOARD_TAG = diecimila
BOARD_SUB = atmega328
ARDUINO_LIBS = Wire SoftwareSerial
OBJDIR = ../build/arduino-mk
# Debian's core needs DECIMAL_DIG for C++; the RoboClaw needs only a 16-byte receive buffer.
CPPFLAGS += -DDECIMAL_DIG=__DECIMAL_DIG__ -D_SS_MAX_RX_BUFF=16
include /usr/share/arduino/Arduino.mk
