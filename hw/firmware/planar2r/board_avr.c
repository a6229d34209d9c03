/* ATmega328P (Arduino UNO, 16 MHz): pins, UART0 and Timer1; wiring in hw/README.md.
 * STEP/DIR on D4-D7 (PORTD 4-7), ENABLE on D8 (PB0, active low), the e-stop button on D2
 * (INT0, normally closed to GND, pull-up: pressed or a broken wire reads high), endstops on
 * D9-D12 or A0-A5. Timer1 runs free at 2 MHz; compare A times the shoulder, B the elbow. */
#ifdef __AVR__
#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"
#include "protocol.h"

#define STEP0 (1 << PD4)
#define DIR0 (1 << PD5)
#define STEP1 (1 << PD6)
#define DIR1 (1 << PD7)
#define ENABLE_N (1 << PB0)
#define ESTOP_IN (1 << PD2)

#define RX_SIZE 128 /* power of two */
static volatile uint8_t rx_buf[RX_SIZE];
static volatile uint8_t rx_head, rx_tail;
volatile uint8_t g_estop;

static inline __attribute__((always_inline)) void emergency_stop(void)
{
    TIMSK1 &= (uint8_t) ~((1 << OCIE1A) | (1 << OCIE1B));
    PORTB |= ENABLE_N;
    stepgen_stop_all(&g_stepgen, P2R_ERR_ESTOP);
    g_estop = 1;
}

void board_init(void)
{
    cli();
    /* The level before the direction: ENABLE must never be driven low (on) at boot. */
    PORTB |= ENABLE_N;
    DDRB |= ENABLE_N;
    PORTD &= (uint8_t) ~(STEP0 | DIR0 | STEP1 | DIR1);
    DDRD |= STEP0 | DIR0 | STEP1 | DIR1;
    DDRD &= (uint8_t)~ESTOP_IN;
    PORTD |= ESTOP_IN; /* pull-up */
    /* UART0: 250000 baud, 8N1, receive interrupt. */
    UCSR0A &= (uint8_t) ~((1 << U2X0) | (1 << MPCM0)); /* UDRE0 is the hardware's: leave it */
    UBRR0H = 0;
    UBRR0L = (uint8_t)(F_CPU / (16UL * P2R_BAUD) - 1);
    UCSR0B = (1 << RXEN0) | (1 << TXEN0) | (1 << RXCIE0);
    UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);
    /* Timer1: normal mode, clk/8; the Arduino core's PWM set-up is undone here. */
    TCCR1A = 0;
    TCCR1B = (1 << CS11);
    TCCR1C = 0;
    TIMSK1 = 0;
    TIFR1 = (1 << OCF1A) | (1 << OCF1B) | (1 << TOV1);
    /* INT0 on the rising edge: the e-stop pressed. Its vector outranks the step timer's. */
    EICRA = (uint8_t)((EICRA & ~((1 << ISC01) | (1 << ISC00))) | (1 << ISC01) | (1 << ISC00));
    EIFR = (1 << INTF0);
    EIMSK |= (1 << INT0);
    sei();
}

ISR(INT0_vect) { emergency_stop(); }

ISR(USART_RX_vect)
{
    static uint8_t stop_run;
    uint8_t b = UDR0;
    /* The stop byte never occurs inside a frame (it is escaped there), so two in a row are
     * the host's e-stop, handled here without waiting behind queued frames. One alone is
     * taken for a corrupted byte and dropped. */
    if (b == P2R_STOP_BYTE) {
        if (++stop_run >= P2R_STOP_RUN)
            emergency_stop();
        return;
    }
    stop_run = 0;
    uint8_t next = (uint8_t)((rx_head + 1) & (RX_SIZE - 1));
    if (next != rx_tail) { /* a full buffer drops the byte; the CRC and resend recover */
        rx_buf[rx_head] = b;
        rx_head = next;
    }
}

int board_uart_read(uint8_t *byte)
{
    if (rx_tail == rx_head)
        return 0;
    *byte = rx_buf[rx_tail];
    rx_tail = (uint8_t)((rx_tail + 1) & (RX_SIZE - 1));
    return 1;
}

/* Transmission from a ring, drained by the UDRE interrupt: the main loop never waits for
 * the line. simavr 1.6 never raises UDRE again once UCSR0B was written 0, as the Arduino
 * core's init() does; board_uart_service() then sends a byte itself when the interrupt has
 * been silent for longer than a byte takes (on a real UNO that never happens). */
#define TX_SIZE 128 /* power of two */
static volatile uint8_t tx_buf[TX_SIZE];
static volatile uint8_t tx_head, tx_tail;
static uint16_t tx_last; /* TCNT1 when a byte last went out */

ISR(USART_UDRE_vect)
{
    if (tx_tail == tx_head) {
        UCSR0B &= (uint8_t)~(1 << UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (uint8_t)((tx_tail + 1) & (TX_SIZE - 1));
    tx_last = TCNT1;
}

uint8_t board_uart_room(void)
{
    return (uint8_t)((tx_tail - tx_head - 1) & (TX_SIZE - 1));
}

void board_uart_service(void)
{
    uint8_t s = board_irq_save();
    if (tx_tail != tx_head && (uint16_t)(TCNT1 - tx_last) > 160) { /* 80 us: two bytes' time */
        UDR0 = tx_buf[tx_tail];
        tx_tail = (uint8_t)((tx_tail + 1) & (TX_SIZE - 1));
        tx_last = TCNT1;
    }
    board_irq_restore(s);
}

void board_uart_write(const uint8_t *data, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        while (!board_uart_room())
            board_uart_service(); /* full: wait for the line (rare: replies are short) */
        uint8_t s = board_irq_save();
        if (tx_tail == tx_head)
            tx_last = TCNT1; /* an idle line: time the silence from now */
        tx_buf[tx_head] = data[i];
        tx_head = (uint8_t)((tx_head + 1) & (TX_SIZE - 1));
        UCSR0B |= (1 << UDRIE0);
        board_irq_restore(s);
    }
}

uint8_t board_irq_save(void)
{
    uint8_t s = SREG;
    cli();
    return s;
}

void board_irq_restore(uint8_t saved) { SREG = saved; }

void board_enable_drivers(uint8_t on)
{
    if (on)
        PORTB &= (uint8_t)~ENABLE_N;
    else
        PORTB |= ENABLE_N;
}

uint8_t board_drivers_enabled(void) { return !(PORTB & ENABLE_N); }

uint32_t board_clock(void)
{
    static uint16_t last;
    static uint32_t total;
    uint8_t s = board_irq_save(); /* a 16-bit read shares TEMP with the ISRs' OCR writes */
    uint16_t now = TCNT1;
    board_irq_restore(s);
    total += (uint16_t)(now - last);
    last = now;
    return total;
}

uint8_t board_input(uint8_t pin, volatile uint8_t **reg, uint8_t *mask)
{
    if (pin >= 9 && pin <= 12) {
        *mask = (uint8_t)(1u << (pin - 8));
        DDRB &= (uint8_t)~*mask;
        PORTB |= *mask;
        *reg = &PINB;
    } else if (pin >= 14 && pin <= 19) {
        *mask = (uint8_t)(1u << (pin - 14));
        DDRC &= (uint8_t)~*mask;
        PORTC |= *mask;
        *reg = &PINC;
    } else {
        return 0;
    }
    return 1;
}

uint8_t board_estop_input(void) { return (PIND & ESTOP_IN) != 0; }

void board_start_axes(uint8_t mask, uint16_t delay)
{
    uint8_t s = board_irq_save();
    uint16_t at = (uint16_t)(TCNT1 + delay);
    if (mask & 1) {
        if (g_stepgen.axis[0].flags & P2R_FLAG_DIR) PORTD |= DIR0; else PORTD &= (uint8_t)~DIR0;
        OCR1A = at;
        TIFR1 = (1 << OCF1A);
        TIMSK1 |= (1 << OCIE1A);
    }
    if (mask & 2) {
        if (g_stepgen.axis[1].flags & P2R_FLAG_DIR) PORTD |= DIR1; else PORTD &= (uint8_t)~DIR1;
        OCR1B = at;
        TIFR1 = (1 << OCF1B);
        TIMSK1 |= (1 << OCIE1B);
    }
    board_irq_restore(s);
}

void board_stop_axes(void)
{
    uint8_t s = board_irq_save();
    TIMSK1 &= (uint8_t) ~((1 << OCIE1A) | (1 << OCIE1B));
    board_irq_restore(s);
}

/* The step interrupt. Both axes' events often fall on the same tick (equal rates), so the
 * handler of one also serves the other when its compare flag is already up: both STEP edges
 * rise in one port write, and the second axis does not wait for the first one's
 * bookkeeping. The bookkeeping also keeps the pulses high for the drivers' minimum width
 * (about 2 us). A step towards a triggered endstop is not made. */
static inline __attribute__((always_inline)) void axis_done(uint8_t axis, p2r_step_action act)
{
    if (act.stop) {
        TIMSK1 &= (uint8_t) ~(axis ? (1 << OCIE1B) : (1 << OCIE1A));
    } else if (axis) {
        OCR1B += act.interval;
    } else {
        OCR1A += act.interval;
    }
}

static inline __attribute__((always_inline)) uint8_t wants_pulse(uint8_t axis)
{
    const p2r_axis *x = &g_stepgen.axis[axis];
    return x->active && !x->starting && !(x->flags & P2R_FLAG_DWELL);
}

static inline __attribute__((always_inline)) void service(uint8_t a_due, uint8_t b_due)
{
    uint8_t rise = 0, hit = 0;
    if (a_due && wants_pulse(0)) {
        if (stepgen_blocked(&g_stepgen.axis[0])) hit |= 1; else rise |= STEP0;
    }
    if (b_due && wants_pulse(1)) {
        if (stepgen_blocked(&g_stepgen.axis[1])) hit |= 2; else rise |= STEP1;
    }
    PORTD |= rise;
    uint8_t dir_set = 0, dir_clear = 0, stop_both = 0;
    if (a_due) {
        if (hit & 1) {
            TIMSK1 &= (uint8_t)~(1 << OCIE1A);
            stop_both |= stepgen_endstop(&g_stepgen, 0);
        } else {
            p2r_step_action act = stepgen_event(&g_stepgen, 0);
            axis_done(0, act);
            stop_both |= act.stop_all;
            if (act.dir) dir_set |= DIR0; else dir_clear |= DIR0;
        }
    }
    if (b_due) {
        if (hit & 2) {
            TIMSK1 &= (uint8_t)~(1 << OCIE1B);
            stop_both |= stepgen_endstop(&g_stepgen, 1);
        } else {
            p2r_step_action act = stepgen_event(&g_stepgen, 1);
            axis_done(1, act);
            stop_both |= act.stop_all;
            if (act.dir) dir_set |= DIR1; else dir_clear |= DIR1;
        }
    }
    if (stop_both) {
        /* Both pulses of this tick are counted; nothing after it. */
        if (g_stepgen.state != P2R_STATE_ERROR)
            stepgen_underrun(&g_stepgen);
        TIMSK1 &= (uint8_t) ~((1 << OCIE1A) | (1 << OCIE1B));
    }
    PORTD &= (uint8_t)~rise;
    PORTD = (uint8_t)((PORTD | dir_set) & ~dir_clear);
}

ISR(TIMER1_COMPA_vect)
{
    uint8_t b_due = (TIFR1 & (1 << OCF1B)) && (TIMSK1 & (1 << OCIE1B));
    if (b_due)
        TIFR1 = (1 << OCF1B); /* served here: its own interrupt must not run as well */
    service(1, b_due);
}

ISR(TIMER1_COMPB_vect)
{
    uint8_t a_due = (TIFR1 & (1 << OCF1A)) && (TIMSK1 & (1 << OCIE1A));
    if (a_due)
        TIFR1 = (1 << OCF1A);
    service(a_due, 1);
}

#endif /* __AVR__ */
