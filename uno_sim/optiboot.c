/* The UNO's boot section in simavr: Optiboot at the boot reset vector, and the DTR reset. */
#include "optiboot.h"

#include <stdio.h>
#include <string.h>

/* ATmega328P with BOOTSZ = 256 words: the boot section starts at byte 0x7E00. */
#define BOOT_START 0x7E00u

static int hex_byte(const char *s, unsigned *out)
{
    return sscanf(s, "%2x", out) == 1 ? 0 : -1;
}

/* One Intel-hex data record into the boot section; 1 at the end record, 0 on, -1 on error.
 * simavr 1.6's own reader mis-merges files with a start-address record, which Optiboot's
 * hex has, so the records are read here. */
static int load_record(avr_t *avr, const char *line, uint32_t *base, const char *path,
                       int lineno)
{
    unsigned count, hi, lo, type, byte, sum;
    if (line[0] != ':' || hex_byte(line + 1, &count) || hex_byte(line + 3, &hi) ||
        hex_byte(line + 5, &lo) || hex_byte(line + 7, &type))
        goto bad;
    sum = count + hi + lo + type;
    uint8_t data[256];
    for (unsigned i = 0; i <= count; i++) {
        if (hex_byte(line + 9 + 2 * i, &byte))
            goto bad;
        sum += byte;
        if (i < count)
            data[i] = (uint8_t)byte;
    }
    if (sum & 0xFF) {
        fprintf(stderr, "uno_sim: %s line %d: checksum error\n", path, lineno);
        return -1;
    }
    if (type == 1)
        return 1;
    if ((type == 2 || type == 4) && count == 2) {
        *base = ((uint32_t)data[0] << 8 | data[1]) << (type == 2 ? 4 : 16);
        return 0;
    }
    if (type != 0)
        return 0; /* start addresses: the reset vector is the fuses' business */
    uint32_t addr = *base + (hi << 8 | lo);
    if (addr < BOOT_START || addr + count > avr->flashend + 1) {
        fprintf(stderr,
                "uno_sim: %s line %d: data at 0x%04x is outside the boot section "
                "0x%04x-0x%04x\n",
                path, lineno, addr, BOOT_START, avr->flashend);
        return -1;
    }
    memcpy(avr->flash + addr, data, count);
    return 0;
bad:
    fprintf(stderr, "uno_sim: %s line %d: not an Intel-hex record\n", path, lineno);
    return -1;
}

int optiboot_install(avr_t *avr, const char *hex_path)
{
    FILE *f = fopen(hex_path, "r");
    if (!f) {
        fprintf(stderr, "uno_sim: cannot read the bootloader %s\n", hex_path);
        return -1;
    }
    char line[600];
    uint32_t base = 0;
    int status = -1, lineno = 0;
    while (fgets(line, sizeof line, f)) {
        lineno++;
        if (line[0] == '\r' || line[0] == '\n')
            continue;
        status = load_record(avr, line, &base, hex_path, lineno);
        if (status != 0)
            break;
    }
    fclose(f);
    if (status != 1) {
        if (status == 0)
            fprintf(stderr, "uno_sim: %s has no end record\n", hex_path);
        return -1;
    }
    avr->reset_pc = BOOT_START;
    avr->pc = BOOT_START;
    /* simavr treats a jump past the loaded ELF's end as a crash; the boot section is code. */
    avr->codeend = avr->flashend;
    return 0;
}

void optiboot_external_reset(avr_t *avr)
{
    avr_reset(avr);
    avr_regbit_set(avr, avr->reset_flags.extrf);
}
