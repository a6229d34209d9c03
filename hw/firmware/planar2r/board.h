/* What the firmware needs from the board; board_avr.c implements it for the ATmega328P. */
#ifndef PLANAR2R_BOARD_H
#define PLANAR2R_BOARD_H

#include <stddef.h>
#include <stdint.h>

#include "stepgen.h"

#ifdef __cplusplus
extern "C" {
#endif

#define P2R_TICK_HZ 2000000UL /* Timer1 at F_CPU / 8 */
#define P2R_BAUD 250000UL     /* exact on a 16 MHz UNO (UBRR = 3) */

extern p2r_stepgen g_stepgen;

void board_init(void);
int board_uart_read(uint8_t *byte);
void board_uart_write(const uint8_t *data, size_t n);
/* Start the axes in mask together, `delay` ticks from now plus each one's first interval. */
void board_start_axes(uint8_t mask, uint16_t delay, const uint16_t first_interval[P2R_AXES]);
void board_stop_axes(void);
void board_enable_drivers(uint8_t on);
uint8_t board_irq_save(void);
void board_irq_restore(uint8_t saved);

#ifdef __cplusplus
}
#endif
#endif
