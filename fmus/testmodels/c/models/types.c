/* types -- every variable type in and out with direct feedthrough (see the spec):
   y.real = k*u.real + offset, y.integer = u.integer + p.integer, y.boolean = u.boolean xor
   p.boolean, y.string = p.string + u.string, y.enum = the item after u.enum (1 -> 2 -> 3 -> 1);
   FMI 3.0 also y.float32 = k*u.float32 + offset (in Float32), y.<int type> = u + 1 wrapping
   modulo 2^bits (computed in unsigned arithmetic), y.binary = p.binary + u.binary. */
#include <string.h>

#include "model.h"

static void concat(char *dst, const char *a, const char *b) {
    size_t na = strlen(a), nb = strlen(b);
    if (na > STR_CAP - 1) na = STR_CAP - 1;
    if (nb > STR_CAP - 1 - na) nb = STR_CAP - 1 - na;
    memmove(dst, a, na);
    memmove(dst + na, b, nb);
    dst[na + nb] = '\0';
}

static void update(Model *m) {
    V(y_real) = V(k) * V(u_real) + V(offset);
    V(y_integer) = (int32_t)((uint32_t)V(u_integer) + (uint32_t)V(p_integer));
    V(y_boolean) = (V(u_boolean) != 0) != (V(p_boolean) != 0);
    concat(V(y_string), V(p_string), V(u_string));
    V(y_enum) = V(u_enum) % 3 + 1;
#if FMI_VERSION == 3
    V(y_float32) = (float)(V(k) * V(u_float32) + V(offset));
    V(y_int8) = (int8_t)(uint8_t)((uint8_t)V(u_int8) + 1u);
    V(y_uint8) = (uint8_t)(V(u_uint8) + 1u);
    V(y_int16) = (int16_t)(uint16_t)((uint16_t)V(u_int16) + 1u);
    V(y_uint16) = (uint16_t)(V(u_uint16) + 1u);
    V(y_uint32) = V(u_uint32) + 1u;
    V(y_int64) = (int64_t)((uint64_t)V(u_int64) + 1u);
    V(y_uint64) = V(u_uint64) + 1u;
    {
        size_t np = V(p_binary).len, nu = V(u_binary).len;
        if (nu > BIN_CAP - np) nu = BIN_CAP - np;
        memmove(V(y_binary).data, V(p_binary).data, np);
        memmove(V(y_binary).data + np, V(u_binary).data, nu);
        V(y_binary).len = np + nu;
    }
#endif
}

const ModelInterface MODEL = {.update = update};
