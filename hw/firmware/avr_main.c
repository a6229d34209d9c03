/* main() for the plain avr-gcc build (the Arduino IDE's core provides its own). */
#include "planar2r/fw.h"

int main(void)
{
    fw_init();
    for (;;)
        fw_poll();
}
