/* The UNO's boot section in simavr: Optiboot at the boot reset vector, and the DTR reset. */
#ifndef PLANAR2R_SIM_OPTIBOOT_H
#define PLANAR2R_SIM_OPTIBOOT_H

#include <sim_avr.h>

/* Load an Intel-hex bootloader into the boot section and point the reset vector at it, as
 * the UNO's fuses do (BOOTSZ 256 words, BOOTRST programmed). Returns 0, or -1 with a
 * message on stderr. */
int optiboot_install(avr_t *avr, const char *hex_path);

/* An external reset, as the UNO's DTR line gives when a host opens its port: the MCU
 * restarts at the boot reset vector with MCUSR.EXTRF set, which is what makes Optiboot
 * listen (after a power-on or watchdog reset it starts the application at once). */
void optiboot_external_reset(avr_t *avr);

#endif
