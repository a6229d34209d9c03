// planar2r firmware for an Arduino UNO driving two STEP/DIR stepper drivers.
// Open this folder in the Arduino IDE and upload; wiring and protocol: hw/README.md.
// The logic lives in the .c files beside this sketch, which also build without the IDE.
#include "fw.h"

void setup() { fw_init(); }

void loop() { fw_poll(); }
