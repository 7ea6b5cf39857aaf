/* The MCAP writer (io/mcap.h), after the specification's record layouts: every integer little
 * endian, strings and byte arrays prefixed by a uint32 length, maps by their uint32 byte length. */
#include "io/mcap.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "io/runfile.h"

#define OP_HEADER 0x01
#define OP_FOOTER 0x02
#define OP_SCHEMA 0x03
#define OP_CHANNEL 0x04
#define OP_MESSAGE 0x05
#define OP_CHUNK 0x06
#define OP_MESSAGE_INDEX 0x07
#define OP_CHUNK_INDEX 0x08
#define OP_STATISTICS 0x0B
#define OP_METADATA 0x0C
#define OP_METADATA_INDEX 0x0D
#define OP_SUMMARY_OFFSET 0x0E
#define OP_DATA_END 0x0F

static const unsigned char MAGIC[8] = { 0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n' };

#define MAX_CHANNELS 64

typedef struct buf {
    unsigned char *p;
    size_t n, cap;
    int oom;
} buf;

static void put(buf *b, const void *d, size_t n)
{
    if (b->oom)
        return;
    if (b->n + n > b->cap) {
        size_t cap = b->cap ? b->cap : 4096;
        while (cap < b->n + n)
            cap *= 2;
        unsigned char *q = realloc(b->p, cap);
        if (!q) {
            b->oom = 1;
            return;
        }
        b->p = q;
        b->cap = cap;
    }
    memcpy(b->p + b->n, d, n);
    b->n += n;
}

static void put_u8(buf *b, uint8_t v) { put(b, &v, 1); }

static void put_le(buf *b, uint64_t v, int bytes)
{
    unsigned char x[8];
    for (int i = 0; i < bytes; i++)
        x[i] = (unsigned char)(v >> (8 * i));
    put(b, x, (size_t)bytes);
}

static void put_str(buf *b, const char *s)
{
    size_t n = strlen(s);
    put_le(b, n, 4);
    put(b, s, n);
}

/* A record: opcode, uint64 length, content. */
static void put_record(buf *b, uint8_t op, const buf *content)
{
    put_u8(b, op);
    put_le(b, content->n, 8);
    put(b, content->p, content->n);
}

typedef struct chunk_index {
    uint64_t start, end, offset, length, mi_offset[MAX_CHANNELS], mi_length, size;
} chunk_index;

struct epsil_mcap {
    FILE *f;
    char path[1024], tmp[1100];
    uint64_t pos;                    /* bytes written to f */
    size_t chunk_bytes;
    buf schemas, channels;           /* their records, for the summary */
    int n_schemas, n_channels;
    buf chunk;                       /* the open chunk's records */
    uint64_t chunk_start, chunk_end;
    int chunk_msgs;
    buf mi[MAX_CHANNELS];            /* per channel: (log_time, offset) pairs of the open chunk */
    uint64_t channel_count[MAX_CHANNELS];
    chunk_index *ci;
    size_t n_ci, cap_ci;
    buf metadata;                    /* Metadata records (data section, at the end) */
    buf md_index;                    /* their Metadata Index records (summary) */
    int n_metadata;
    uint64_t msg_count, msg_start, msg_end;
    int failed;
};

uint32_t epsil_crc32(uint32_t crc, const void *data, size_t len)
{
    static uint32_t table[256];
    static int ready;
    if (!ready) { /* reflected CRC-32 (IEEE 802.3), polynomial 0xEDB88320 */
        for (uint32_t i = 0; i < 256; i++) {
            uint32_t c = i;
            for (int k = 0; k < 8; k++)
                c = c & 1 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
            table[i] = c;
        }
        ready = 1;
    }
    const unsigned char *p = data;
    crc = ~crc;
    for (size_t i = 0; i < len; i++)
        crc = table[(crc ^ p[i]) & 0xff] ^ (crc >> 8);
    return ~crc;
}

static int emit(epsil_mcap *m, const void *d, size_t n)
{
    if (m->failed || fwrite(d, 1, n, m->f) != n) {
        m->failed = 1;
        return -EIO;
    }
    m->pos += n;
    return 0;
}

static int emit_buf(epsil_mcap *m, const buf *b)
{
    if (b->oom) {
        m->failed = 1;
        return -ENOMEM;
    }
    return emit(m, b->p, b->n);
}

int epsil_mcap_open(const char *path, const char *profile, size_t chunk_bytes, epsil_mcap **ret, epsil_error *err)
{
    *ret = NULL;
    epsil_mcap *m = calloc(1, sizeof *m);
    if (!m)
        return epsil_fail(err, -ENOMEM, "%s: out of memory", path);
    snprintf(m->path, sizeof m->path, "%s", path);
    if (epsil_atomic_tmp_path(path, m->tmp, sizeof m->tmp, err) < 0) {
        free(m);
        return -ENAMETOOLONG;
    }
    m->f = fopen(m->tmp, "wb");
    if (!m->f) {
        int e = errno;
        free(m);
        return epsil_fail(err, -e, "%s: cannot create: %s", path, strerror(e));
    }
    m->chunk_bytes = chunk_bytes ? chunk_bytes : 1u << 20;
    m->msg_start = UINT64_MAX;
    buf h = { 0 }, rec = { 0 };
    put_str(&h, profile ? profile : "");
    put_str(&h, "epsil " EPSIL_BUILD_REV);
    put_record(&rec, OP_HEADER, &h);
    int rc = emit(m, MAGIC, sizeof MAGIC);
    if (rc == 0)
        rc = emit_buf(m, &rec);
    free(h.p);
    free(rec.p);
    if (rc < 0) {
        epsil_mcap_abort(m);
        return epsil_fail(err, rc, "%s: write failed", path);
    }
    *ret = m;
    return 0;
}

int epsil_mcap_schema(epsil_mcap *m, const char *name, const char *encoding, const void *data, size_t len,
                      epsil_error *err)
{
    buf c = { 0 }, rec = { 0 };
    const uint16_t id = (uint16_t)(m->n_schemas + 1);
    put_le(&c, id, 2);
    put_str(&c, name);
    put_str(&c, encoding);
    put_le(&c, len, 4);
    put(&c, data, len);
    put_record(&rec, OP_SCHEMA, &c);
    put(&m->schemas, rec.p, rec.n);
    int rc = emit_buf(m, &rec);
    free(c.p);
    free(rec.p);
    if (rc < 0 || m->schemas.oom)
        return epsil_fail(err, rc < 0 ? rc : -ENOMEM, "%s: cannot write schema %s", m->path, name);
    m->n_schemas++;
    return id;
}

int epsil_mcap_channel(epsil_mcap *m, uint16_t schema_id, const char *topic, const char *message_encoding,
                       epsil_error *err)
{
    if (m->n_channels >= MAX_CHANNELS)
        return epsil_fail(err, -ENOSPC, "%s: more than %d channels", m->path, MAX_CHANNELS);
    buf c = { 0 }, rec = { 0 };
    const uint16_t id = (uint16_t)m->n_channels;
    put_le(&c, id, 2);
    put_le(&c, schema_id, 2);
    put_str(&c, topic);
    put_str(&c, message_encoding);
    put_le(&c, 0, 4); /* metadata: an empty map */
    put_record(&rec, OP_CHANNEL, &c);
    put(&m->channels, rec.p, rec.n);
    int rc = emit_buf(m, &rec);
    free(c.p);
    free(rec.p);
    if (rc < 0 || m->channels.oom)
        return epsil_fail(err, rc < 0 ? rc : -ENOMEM, "%s: cannot write channel %s", m->path, topic);
    m->n_channels++;
    return id;
}

/* Write the open chunk and its message indexes; remember its index entry. */
static int flush_chunk(epsil_mcap *m)
{
    if (m->chunk_msgs == 0)
        return 0;
    if (m->n_ci == m->cap_ci) {
        size_t cap = m->cap_ci ? 2 * m->cap_ci : 64;
        chunk_index *p = realloc(m->ci, cap * sizeof *p);
        if (!p)
            return -ENOMEM;
        m->ci = p;
        m->cap_ci = cap;
    }
    chunk_index *ci = &m->ci[m->n_ci++];
    memset(ci, 0, sizeof *ci);
    ci->start = m->chunk_start;
    ci->end = m->chunk_end;
    ci->offset = m->pos;
    ci->size = m->chunk.n;
    buf c = { 0 }, rec = { 0 };
    put_le(&c, m->chunk_start, 8);
    put_le(&c, m->chunk_end, 8);
    put_le(&c, m->chunk.n, 8);
    put_le(&c, epsil_crc32(0, m->chunk.p, m->chunk.n), 4);
    put_str(&c, "");
    put_le(&c, m->chunk.n, 8);
    put(&c, m->chunk.p, m->chunk.n);
    put_record(&rec, OP_CHUNK, &c);
    int rc = emit_buf(m, &rec);
    ci->length = rec.n;
    const uint64_t mi_start = m->pos;
    for (int ch = 0; ch < m->n_channels && rc == 0; ch++) {
        if (m->mi[ch].n == 0)
            continue;
        buf mc = { 0 }, mr = { 0 };
        put_le(&mc, (uint64_t)ch, 2);
        put_le(&mc, m->mi[ch].n, 4);
        put(&mc, m->mi[ch].p, m->mi[ch].n);
        put_record(&mr, OP_MESSAGE_INDEX, &mc);
        ci->mi_offset[ch] = m->pos;
        rc = emit_buf(m, &mr);
        free(mc.p);
        free(mr.p);
        m->mi[ch].n = 0;
    }
    ci->mi_length = m->pos - mi_start;
    free(c.p);
    free(rec.p);
    m->chunk.n = 0;
    m->chunk_msgs = 0;
    return rc;
}

int epsil_mcap_message(epsil_mcap *m, uint16_t channel, uint32_t sequence, uint64_t log_time,
                       uint64_t publish_time, const void *data, size_t len, epsil_error *err)
{
    if (channel >= m->n_channels)
        return epsil_fail(err, -EINVAL, "%s: channel %u not declared", m->path, channel);
    if (m->chunk_msgs == 0) {
        m->chunk_start = log_time;
        m->chunk_end = log_time;
    }
    put_le(&m->mi[channel], log_time, 8);
    put_le(&m->mi[channel], m->chunk.n, 8); /* offset within the chunk's records */
    put_u8(&m->chunk, OP_MESSAGE);
    put_le(&m->chunk, 2 + 4 + 8 + 8 + len, 8);
    put_le(&m->chunk, channel, 2);
    put_le(&m->chunk, sequence, 4);
    put_le(&m->chunk, log_time, 8);
    put_le(&m->chunk, publish_time, 8);
    put(&m->chunk, data, len);
    if (m->chunk.oom || m->mi[channel].oom)
        return epsil_fail(err, -ENOMEM, "%s: out of memory", m->path);
    m->chunk_msgs++;
    m->chunk_start = log_time < m->chunk_start ? log_time : m->chunk_start;
    m->chunk_end = log_time > m->chunk_end ? log_time : m->chunk_end;
    m->msg_start = log_time < m->msg_start ? log_time : m->msg_start;
    m->msg_end = log_time > m->msg_end ? log_time : m->msg_end;
    m->msg_count++;
    m->channel_count[channel]++;
    int rc = m->chunk.n >= m->chunk_bytes ? flush_chunk(m) : 0;
    return rc < 0 ? epsil_fail(err, rc, "%s: write failed", m->path) : 0;
}

int epsil_mcap_metadata(epsil_mcap *m, const char *name, const char *const *keys, const char *const *vals, size_t n,
                        epsil_error *err)
{
    buf c = { 0 }, map = { 0 };
    put_str(&c, name);
    for (size_t i = 0; i < n; i++) {
        put_str(&map, keys[i]);
        put_str(&map, vals[i]);
    }
    put_le(&c, map.n, 4);
    put(&c, map.p, map.n);
    const uint64_t at = m->metadata.n; /* offset within the metadata block, fixed up at the end */
    put_record(&m->metadata, OP_METADATA, &c);
    buf ic = { 0 };
    put_le(&ic, at, 8);
    put_le(&ic, m->metadata.n - at, 8);
    put_str(&ic, name);
    put_record(&m->md_index, OP_METADATA_INDEX, &ic);
    free(ic.p);
    int oom = c.oom || map.oom || m->metadata.oom || m->md_index.oom;
    free(c.p);
    free(map.p);
    if (oom)
        return epsil_fail(err, -ENOMEM, "%s: out of memory", m->path);
    m->n_metadata++;
    return 0;
}

static void put_statistics(epsil_mcap *m, buf *out)
{
    buf c = { 0 }, map = { 0 };
    put_le(&c, m->msg_count, 8);
    put_le(&c, (uint64_t)m->n_schemas, 2);
    put_le(&c, (uint64_t)m->n_channels, 4);
    put_le(&c, 0, 4); /* attachments */
    put_le(&c, (uint64_t)m->n_metadata, 4);
    put_le(&c, m->n_ci, 4);
    put_le(&c, m->msg_count ? m->msg_start : 0, 8);
    put_le(&c, m->msg_end, 8);
    for (int ch = 0; ch < m->n_channels; ch++) {
        put_le(&map, (uint64_t)ch, 2);
        put_le(&map, m->channel_count[ch], 8);
    }
    put_le(&c, map.n, 4);
    put(&c, map.p, map.n);
    put_record(out, OP_STATISTICS, &c);
    free(c.p);
    free(map.p);
}

static void put_chunk_indexes(const epsil_mcap *m, buf *out)
{
    for (size_t i = 0; i < m->n_ci; i++) {
        const chunk_index *ci = &m->ci[i];
        buf c = { 0 }, map = { 0 };
        put_le(&c, ci->start, 8);
        put_le(&c, ci->end, 8);
        put_le(&c, ci->offset, 8);
        put_le(&c, ci->length, 8);
        for (int ch = 0; ch < m->n_channels; ch++)
            if (ci->mi_offset[ch]) {
                put_le(&map, (uint64_t)ch, 2);
                put_le(&map, ci->mi_offset[ch], 8);
            }
        put_le(&c, map.n, 4);
        put(&c, map.p, map.n);
        put_le(&c, ci->mi_length, 8);
        put_str(&c, "");
        put_le(&c, ci->size, 8); /* compressed size: stored as is */
        put_le(&c, ci->size, 8);
        put_record(out, OP_CHUNK_INDEX, &c);
        free(c.p);
        free(map.p);
    }
}

static void put_summary_offset(buf *out, uint8_t op, uint64_t start, uint64_t len)
{
    if (len == 0)
        return;
    buf c = { 0 };
    put_u8(&c, op);
    put_le(&c, start, 8);
    put_le(&c, len, 8);
    put_record(out, OP_SUMMARY_OFFSET, &c);
    free(c.p);
}

/* Data End, the summary section and its offsets, the footer with the summary CRC, the magic. */
static int write_tail(epsil_mcap *m)
{
    int rc = flush_chunk(m);
    /* the Metadata records close the data section; their index entries get the file offsets */
    const uint64_t md_at = m->pos;
    if (rc == 0)
        rc = emit_buf(m, &m->metadata);
    for (size_t o = 0; o + 9 + 16 <= m->md_index.n;) {
        unsigned char *p = m->md_index.p + o + 9;
        uint64_t off = 0, len = 0;
        for (int i = 0; i < 8; i++)
            off |= (uint64_t)p[i] << (8 * i);
        off += md_at;
        for (int i = 0; i < 8; i++)
            p[i] = (unsigned char)(off >> (8 * i));
        for (int i = 0; i < 8; i++)
            len |= (uint64_t)m->md_index.p[o + 1 + i] << (8 * i);
        o += 9 + len;
    }
    buf de = { 0 }, rec = { 0 };
    put_le(&de, 0, 4); /* data section CRC: not computed (0 is allowed) */
    put_record(&rec, OP_DATA_END, &de);
    if (rc == 0)
        rc = emit_buf(m, &rec);
    free(de.p);
    free(rec.p);
    const uint64_t summary_start = m->pos;
    buf sum = { 0 };
    const uint64_t o_sch = summary_start;
    put(&sum, m->schemas.p, m->schemas.n);
    const uint64_t o_ch = summary_start + sum.n;
    put(&sum, m->channels.p, m->channels.n);
    const uint64_t o_st = summary_start + sum.n;
    put_statistics(m, &sum);
    const uint64_t o_ci = summary_start + sum.n;
    put_chunk_indexes(m, &sum);
    const uint64_t o_md = summary_start + sum.n;
    put(&sum, m->md_index.p, m->md_index.n);
    const uint64_t end = summary_start + sum.n, offsets_start = end;
    put_summary_offset(&sum, OP_SCHEMA, o_sch, o_ch - o_sch);
    put_summary_offset(&sum, OP_CHANNEL, o_ch, o_st - o_ch);
    put_summary_offset(&sum, OP_STATISTICS, o_st, o_ci - o_st);
    put_summary_offset(&sum, OP_CHUNK_INDEX, o_ci, o_md - o_ci);
    put_summary_offset(&sum, OP_METADATA_INDEX, o_md, end - o_md);
    /* footer: the CRC covers the summary section and the footer up to summary_offset_start */
    put_u8(&sum, OP_FOOTER);
    put_le(&sum, 8 + 8 + 4, 8);
    put_le(&sum, summary_start, 8);
    put_le(&sum, offsets_start, 8);
    if (!sum.oom)
        put_le(&sum, epsil_crc32(0, sum.p, sum.n), 4);
    if (rc == 0)
        rc = emit_buf(m, &sum);
    free(sum.p);
    if (rc == 0)
        rc = emit(m, MAGIC, sizeof MAGIC);
    return rc;
}

static void free_all(epsil_mcap *m)
{
    free(m->schemas.p);
    free(m->channels.p);
    free(m->chunk.p);
    free(m->metadata.p);
    free(m->md_index.p);
    for (int i = 0; i < MAX_CHANNELS; i++)
        free(m->mi[i].p);
    free(m->ci);
    free(m);
}

int epsil_mcap_close(epsil_mcap *m, epsil_error *err)
{
    int rc = write_tail(m);
    if (fclose(m->f) != 0 && rc == 0)
        rc = -EIO;
    m->f = NULL;
    if (rc < 0) {
        unlink(m->tmp);
        rc = epsil_fail(err, rc, "%s: write failed", m->path);
    } else {
        rc = epsil_atomic_commit(m->tmp, m->path, err);
    }
    free_all(m);
    return rc;
}

void epsil_mcap_abort(epsil_mcap *m)
{
    if (!m)
        return;
    if (m->f)
        fclose(m->f);
    unlink(m->tmp);
    free_all(m);
}
