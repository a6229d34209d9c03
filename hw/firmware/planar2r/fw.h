/* planar2r firmware entry points: fw_init() once, fw_poll() forever. */
#ifndef PLANAR2R_FW_H
#define PLANAR2R_FW_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

void fw_init(void);
void fw_poll(void);
/* Handle one received frame (also used by the native tests). */
void fw_handle(uint8_t seq, const uint8_t *payload, uint8_t len);

#ifdef __cplusplus
}
#endif
#endif
