/* Shared by balancectl's C extensions (controllers/_momentum_kernel.c, sim/_state_kernel.c). */
#ifndef BALANCECTL_BUFFERS_H
#define BALANCECTL_BUFFERS_H

/* A struct format of one item of type `code` in this machine's byte order ("d", "@d", "=d", or
 * "<d" on a little-endian machine): a buffer in the other byte order would be misread. */
static int native_format(const char *fmt, char code) {
    const int little = *(const char *)&(int){1} == 1;
    if (*fmt == '@' || *fmt == '=' || (*fmt == '<' && little) || (*fmt == '>' && !little)) fmt++;
    return fmt[0] == code && fmt[1] == '\0';
}

#endif
