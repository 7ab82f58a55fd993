/*
 * The wire format between a standalone FMU's loader in a host process whose Python cannot serve
 * the FMU (another version) and the FMU's server process (fmi2_server.c), which runs the FMU with
 * the interpreter it carries. One socket per instance; the host sends a request, the server
 * answers with any number of log frames and then one result frame:
 *
 *   request: int32 function, uint32 length, payload
 *   frame:   int32 kind (FRAME_LOG, FRAME_RESULT), uint32 length, payload
 *            log payload: int32 status, category\0, message\0
 *            result payload: int32 status, then the function's outputs
 *
 * Numbers are in the machine's own byte order (both ends are the same machine).
 */
#ifndef TRIWHEEL_FMI2_REMOTE_H
#define TRIWHEEL_FMI2_REMOTE_H

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

enum {
    R_INSTANTIATE = 1, R_FREE_INSTANCE, R_SET_DEBUG_LOGGING, R_SETUP_EXPERIMENT, R_ENTER_INIT, R_EXIT_INIT,
    R_TERMINATE, R_RESET, R_GET_REAL, R_GET_INTEGER, R_GET_BOOLEAN, R_GET_STRING, R_SET_REAL, R_SET_INTEGER,
    R_SET_BOOLEAN, R_SET_STRING, R_DO_STEP, R_CANCEL_STEP, R_GET_STATUS, R_GET_REAL_STATUS, R_GET_INTEGER_STATUS,
    R_GET_BOOLEAN_STATUS, R_GET_STRING_STATUS, R_GET_STATE, R_SET_STATE, R_FREE_STATE, R_STATE_SIZE,
    R_SERIALIZE_STATE, R_DESERIALIZE_STATE,
};
enum { FRAME_LOG = 1, FRAME_RESULT = 2 };
/* the server's file descriptor of its socket */
#define REMOTE_FD 3
/* the largest frame either end accepts */
#define REMOTE_MAX (64u << 20)

typedef struct {
    char* data;
    size_t len, cap, at;             /* at: the read position */
    int bad;                         /* out of memory, or read past the end */
} Buf;

static void buf_put(Buf* b, const void* p, size_t n)
{
    if (b->bad)
        return;
    if (b->len + n > b->cap) {
        size_t cap = b->cap ? b->cap : 256;
        while (cap < b->len + n)
            cap *= 2;
        char* grown = realloc(b->data, cap);
        if (!grown) {
            b->bad = 1;
            return;
        }
        b->data = grown;
        b->cap = cap;
    }
    memcpy(b->data + b->len, p, n);
    b->len += n;
}

static void put_i32(Buf* b, int32_t v) { buf_put(b, &v, sizeof v); }
static void put_u64(Buf* b, uint64_t v) { buf_put(b, &v, sizeof v); }
static void put_f64(Buf* b, double v) { buf_put(b, &v, sizeof v); }
static void put_str(Buf* b, const char* s) { buf_put(b, s ? s : "", strlen(s ? s : "") + 1); }

static const void* buf_get(Buf* b, size_t n)
{
    if (b->bad || b->at + n > b->len) {
        b->bad = 1;
        return NULL;
    }
    const void* p = b->data + b->at;
    b->at += n;
    return p;
}

static int32_t get_i32(Buf* b) { int32_t v = 0; const void* p = buf_get(b, sizeof v); if (p) memcpy(&v, p, sizeof v); return v; }
static uint64_t get_u64(Buf* b) { uint64_t v = 0; const void* p = buf_get(b, sizeof v); if (p) memcpy(&v, p, sizeof v); return v; }
static double get_f64(Buf* b) { double v = 0; const void* p = buf_get(b, sizeof v); if (p) memcpy(&v, p, sizeof v); return v; }

/* A string in place (NUL-terminated inside the buffer), or "" past the end. */
static const char* get_str(Buf* b)
{
    if (b->bad)
        return "";
    const char* s = b->data + b->at;
    const char* end = memchr(s, 0, b->len - b->at);
    if (!end) {
        b->bad = 1;
        return "";
    }
    b->at += (size_t)(end - s) + 1;
    return s;
}

static void buf_reset(Buf* b)
{
    b->len = b->at = 0;
    b->bad = 0;
}

#include <errno.h>
#include <sys/socket.h>
#include <unistd.h>

static int write_all(int fd, const void* p, size_t n)
{
    const char* c = p;
    while (n) {
        ssize_t k = send(fd, c, n, MSG_NOSIGNAL);
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0)
            return -1;
        c += k;
        n -= (size_t)k;
    }
    return 0;
}

static int read_all(int fd, void* p, size_t n)
{
    char* c = p;
    while (n) {
        ssize_t k = read(fd, c, n);
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0)
            return -1;
        c += k;
        n -= (size_t)k;
    }
    return 0;
}

/* One frame (a request or an answer): its kind, then the buffer. 0 or -1. */
static int send_frame(int fd, int32_t kind, const Buf* b)
{
    uint32_t len = (uint32_t)b->len;
    if (b->bad || write_all(fd, &kind, sizeof kind) || write_all(fd, &len, sizeof len))
        return -1;
    return len ? write_all(fd, b->data, len) : 0;
}

static int recv_frame(int fd, int32_t* kind, Buf* b)
{
    uint32_t len;
    buf_reset(b);
    if (read_all(fd, kind, sizeof *kind) || read_all(fd, &len, sizeof len) || len > REMOTE_MAX)
        return -1;
    if (len > b->cap) {
        char* grown = realloc(b->data, len);
        if (!grown)
            return -1;
        b->data = grown;
        b->cap = len;
    }
    b->len = len;
    return len ? read_all(fd, b->data, len) : 0;
}

#endif
