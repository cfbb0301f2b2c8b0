/* Sizes of the caller-owned firmware state on the target ABI, read back from
 * this object's symbol table by the size report (never linked into a program). */
#include "feedrig/fr_axis.h"

char fr_ram_axis_bytes[sizeof(fr_axis_t)];
char fr_ram_trace_buffer_bytes[sizeof(((fr_trace_t *)0)->buf)];
