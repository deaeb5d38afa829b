/* The CAN network's default path compiled: the CiA 402 drive nodes, the host's PDO
 * handling, the wire (arbitration, worst-case frame length, latency) and the candump
 * lines, advanced from frame event to frame event as can_bus/network.py does it.
 *
 * The Python nodes are the reference: every decision here is theirs, in their order
 * (can_bus/cia402.py, cia402_states.py, host_node.py, network.py, wire.py), so that the
 * frames, the outputs and the reports are bit-identical (tests/test_can_compiled.py).
 * What this path does not carry (faults, drops, planned SDO writes, a replay host, the
 * virtual transport, exact stuffing) stays on the Python path; can_bus/compiled.py
 * decides. A frame the compiled nodes have no answer for stops the run with
 * CBUS_UNSUPPORTED instead of being answered differently.
 *
 * The whole state is one flat struct without pointers: a snapshot is a copy of its
 * bytes. Python reads the reports (counters, events, frames) from the out struct when
 * it drains it. cbus_run returns CBUS_HOST at a control cycle that needs the host function
 * and goes on from there at the next call: in between, Python runs the function, or the
 * stepping kernel (cosim/master/c/kernel.c) runs one written in C and hands its results
 * to cbus_host_result, which refuses and clips them as the Python host node does.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#define MAX_DRIVES 32
#define MAX_BUSES 2
#define MAX_SIGNALS 4
#define MAX_ACTUALS 4
#define MAX_VALUES 256
#define MAX_SENSORS 16
#define QUEUE_CAP 512
#define OUTBOX_CAP 8
#ifndef OUT_CAP               /* (a test builds it smaller, to drain often) */
#define OUT_CAP 256        /* frames and events per call before Python drains them */
#endif
#define OUT_MARGIN 64      /* one event time never adds more than this */

enum { CBUS_DONE = 0, CBUS_HOST = 1, CBUS_FULL = 2, CBUS_UNSUPPORTED = -1, CBUS_OVERFLOW = -2, CBUS_NAN = -3 };

/* CiA 402 states in can_bus.cia402_words.State order, commands, modes */
enum { S_NOT_READY, S_SOD, S_RTSO, S_SO, S_OE, S_QSA, S_FRA, S_FAULT, N_STATES };
enum { C_NONE = -1, C_SHUTDOWN, C_SWITCH_ON, C_ENABLE, C_DISABLE_VOLTAGE, C_QUICK_STOP };
enum { M_CSP = 8, M_CSV = 9, M_CST = 10 };
enum { NMT_NONE = -1, NMT_BOOT = 0x00, NMT_STOPPED = 0x04, NMT_OP = 0x05, NMT_PRE = 0x7F };
enum { KW_POSITION, KW_VELOCITY, KW_TORQUE, KW_CURRENT };

/* Rx outcomes counted by a node (DriveNode._count), in can_bus.compiled.NODE_COUNTERS order */
enum { NC_BAD_LENGTH, NC_OUT_OF_RANGE, NC_NOT_FOR_NODE, NC_NOT_OPERATIONAL, NC_WRONG_MODE, NC_TPDO_SATURATED,
       NC_RPDO_TIMEOUT, N_NODE_COUNTERS };
enum { HC_BAD_FRAMES, HC_UNKNOWN_FRAMES, HC_REBOOTS, HC_HEARTBEAT_LOST, N_HOST_COUNTERS };
/* Events for the Python reports, in can_bus.compiled.EVENTS order */
enum { EV_NODE_COUNT, EV_NODE_BAD, EV_NODE_STATE, EV_NODE_INVALID, EV_WATCHDOG, EV_HOST_COUNT, EV_HOST_STATE,
       EV_HOST_EMCY, EV_HOST_HEARTBEAT, EV_HOST_SDO_ABORT, EV_NODE_MODE, EV_NODE_NMT };
/* frame kinds in can_bus.compiled.KINDS order */
enum { K_NMT, K_SYNC, K_EMCY, K_TPDO1, K_RPDO1, K_RPDO2, K_SDO_TX, K_SDO_RX, K_HEARTBEAT, K_OTHER, N_KINDS };

#define SYNC_ID 0x080
#define CW_FAULT_RESET 0x80
#define CW_HALT 0x100

typedef struct {
    int32_t id, len, src;
    int64_t seq, queued;
    uint8_t data[8];
} frame_t;

typedef struct {
    int64_t deliver;
    frame_t f;
} inflight_t;

typedef struct {
    int64_t bitrate, latency_ns;
    int32_t bits_dlc[9];
    int32_t n_pending, busy, cur_bits, n_inflight, head;
    int64_t end_ns, frames, bits;
    frame_t pending[QUEUE_CAP];
    frame_t cur;
    inflight_t inflight[QUEUE_CAP];
} wire_t;

/* A message's layout: little-endian integer signals on byte boundaries; scale 0 means
 * cantools' identity conversion, else raw = round(value / scale), value = raw * scale. */
typedef struct {
    int32_t offset, size, is_signed;
    double scale, lo, hi;      /* a received value must lie in [lo, hi] (range +- half a bit) */
    double min, max;           /* the DBC range: what a sent value is saturated to */
} signal_t;

typedef struct {
    int32_t id, length, n;
    signal_t s[MAX_SIGNALS];
} message_t;

typedef struct {
    /* configuration */
    int32_t node_id, bus, link_mode, supported, position_mode, commanded, n_rpdo;
    int32_t n_actuals, actual_kw[MAX_ACTUALS], actual_in[MAX_ACTUALS], pos_in;
    int32_t n_feedback, fb_signal[MAX_SIGNALS], fb_slot[MAX_SIGNALS], fb_position[MAX_SIGNALS], sw_slot;
    int32_t setpoint_signal[2];        /* the setpoint's signal in RPDO1, RPDO2 */
    int32_t setpoint_index[2];         /* its object: 0x60FF, 0x6071 or 0x607A */
    int32_t tpdo_object[MAX_SIGNALS];  /* the actual-value keyword per TPDO signal (-1: statusword) */
    int32_t host_sp_signal;            /* the signal of the link's RPDO the host writes */
    message_t rpdo[2], tpdo, emcy;
    uint8_t mode_request[8];           /* the host's SDO download of 0x6060 */
    /* object dictionary (the entries the default path reads) */
    int32_t cw, mode, abort_option, qs_option, err_reg, err_code, statusword, voltage_present;
    int32_t rpdo_tt[2];
    double rpdo_timer_ms[2];
    double sp_vel, sp_tor, sp_pos;
    double act[4];                     /* position, velocity, torque, current */
    double vel_window, pos_window, tor_window, qs_decel;
    double max_torque, max_vel, pos_lo, pos_hi;
    int32_t has_max_vel, has_pos_limits;
    /* NMT and state machine */
    int32_t nmt, state, sm_cw, invalid;
    /* the drive's own state (DriveNode) */
    int32_t has_pending, pend_cw, pend_index, follows, clipped, saturated, halted, wrong_mode, sampled;
    double pend_value, hold;
    int32_t armed[2];
    int64_t deadline[2];
    int32_t qs_set, qs_t0_set, now_set;
    double qs_v0;
    int64_t qs_t0, now_ns;
    int32_t n_out;
    frame_t out[OUTBOX_CAP];
    /* the network's side of the drive */
    int32_t dirty, hold_output;
    double from, to;
    int64_t t_from;
} node_t;

typedef struct {
    int32_t n_values, n_sensors, sensor_in[MAX_SENSORS], sensor_slot[MAX_SENSORS];
    double values[MAX_VALUES];
    int32_t booted[MAX_DRIVES], mode_confirmed[MAX_DRIVES], tpdo_seen[MAX_DRIVES], fresh[MAX_DRIVES];
    int32_t state[MAX_DRIVES], nmt_state[MAX_DRIVES], heartbeat_lost[MAX_DRIVES], was_enabled[MAX_DRIVES];
    int64_t cw[MAX_DRIVES], heartbeat_ns[MAX_DRIVES];
    double setpoint[MAX_DRIVES], position[MAX_DRIVES], restart[MAX_DRIVES];
    int32_t started, cycles_enabled, last_cycle_set;
    int64_t last_cycle_ns, calls;
    double restart_accel;
    /* a host function in C (the stepping kernel's): where its results go, their ranges,
     * and the calls and refused values since Python last counted them */
    int32_t n_results, result_link[MAX_DRIVES];
    double lo[MAX_DRIVES], hi[MAX_DRIVES];
    int64_t function_calls, not_finite, clipped;
} host_t;

typedef struct {
    int32_t n_drives, n_buses, interpolate, has_hb, resume;
    int64_t period_ns, hb_ns, hb_consumer_ns, t0, now, next_cycle, next_hb, seq, unknown, resume_t;
    int64_t kinds[N_KINDS], worst[N_KINDS];
    int64_t node_counters[MAX_DRIVES][N_NODE_COUNTERS], host_counters[N_HOST_COUNTERS];
    double last_timestamp;
    int32_t have_timestamp;
    wire_t wire[MAX_BUSES];
    node_t node[MAX_DRIVES];
    host_t host;
} cbus_t;

/* What a call produced, drained by Python after it. */
typedef struct {
    int64_t t, a, b;
    int32_t kind, who, len, has_t;
    uint8_t data[8];
} event_t;

typedef struct {
    int32_t n_frames, n_events, text_len, error;
    int64_t frame_t_ns[OUT_CAP];
    int32_t frame_bus[OUT_CAP], frame_id[OUT_CAP], frame_len[OUT_CAP];
    uint8_t frame_data[OUT_CAP][8];
    event_t events[OUT_CAP + 1];
    char text[OUT_CAP * 64];
} cbus_out_t;

size_t cbus_size(void) { return sizeof(cbus_t); }
size_t cbus_out_size(void) { return sizeof(cbus_out_t); }

/* -- reports -------------------------------------------------------------------------- */
static event_t *event(cbus_out_t *o, int kind, int who, int64_t t, int64_t a, int64_t b) {
    event_t *e = &o->events[o->n_events];   /* the last slot takes what does not fit: an overflow */
    if (o->n_events < OUT_CAP) o->n_events++;
    else o->error = CBUS_OVERFLOW;
    memset(e, 0, sizeof *e);
    e->kind = kind, e->who = who, e->t = t, e->has_t = 1, e->a = a, e->b = b;
    return e;
}

static void node_count(cbus_t *s, cbus_out_t *o, int i, int counter) {
    s->node_counters[i][counter]++;
    event(o, EV_NODE_COUNT, i, 0, counter, 0);
}

static void host_count(cbus_t *s, cbus_out_t *o, int counter) {
    s->host_counters[counter]++;
    event(o, EV_HOST_COUNT, -1, 0, counter, 0);
}

static int kind_of(int id) {
    if (id == 0x000) return K_NMT;
    if (id == SYNC_ID) return K_SYNC;
    switch (id & 0x780) {
    case 0x080: return K_EMCY;
    case 0x180: return K_TPDO1;
    case 0x200: return K_RPDO1;
    case 0x300: return K_RPDO2;
    case 0x580: return K_SDO_TX;
    case 0x600: return K_SDO_RX;
    case 0x700: return K_HEARTBEAT;
    }
    return K_OTHER;
}

/* -- values as Python computes them ---------------------------------------------------- */
static double py_clip(double v, double lo, double hi) {   /* min(max(v, lo), hi) */
    double c = lo > v ? lo : v;
    return hi < c ? hi : c;
}

/* -- the message codec (can_bus.pdo_codec over cantools' conversions) ------------------ */
static int64_t to_raw(const signal_t *g, double v, int *bad) {
    double r = g->scale == 0.0 ? v : v / g->scale;
    if (!isfinite(r)) { *bad = 1; return 0; }   /* round() of NaN or inf raises in Python */
    return (int64_t)nearbyint(r);
}

static int encode(const message_t *m, const double *values, uint8_t *data) {
    int bad = 0;
    memset(data, 0, 8);
    for (int k = 0; k < m->n; k++) {
        const signal_t *g = &m->s[k];
        uint64_t raw = (uint64_t)to_raw(g, values[k], &bad);
        for (int b = 0; b < g->size; b++) data[g->offset + b] = (uint8_t)(raw >> (8 * b));
    }
    return bad ? CBUS_NAN : 0;
}

static double decode_signal(const signal_t *g, const uint8_t *data) {
    uint64_t raw = 0;
    for (int b = 0; b < g->size; b++) raw |= (uint64_t)data[g->offset + b] << (8 * b);
    int64_t v = (int64_t)raw;
    if (g->is_signed && g->size < 8 && (raw >> (8 * g->size - 1)) & 1) v -= (int64_t)1 << (8 * g->size);
    return g->scale == 0.0 ? (double)v : (double)v * g->scale + 0.0;
}

/* decoded values of every signal; 1 if one lies outside its range (Codec.out_of_range) */
static int decode(const message_t *m, const uint8_t *data, double *values) {
    int out = 0;
    for (int k = 0; k < m->n; k++) {
        values[k] = decode_signal(&m->s[k], data);
        if (!(m->s[k].lo <= values[k] && values[k] <= m->s[k].hi)) out = 1;
    }
    return out;
}

/* -- the wire (can_bus.wire.Wire) ------------------------------------------------------ */
static int queue(cbus_t *s, int bus, int id, const uint8_t *data, int len, int src, int64_t t) {
    wire_t *w = &s->wire[bus];
    if (w->n_pending >= QUEUE_CAP) return CBUS_OVERFLOW;
    frame_t *f = &w->pending[w->n_pending++];
    f->id = id, f->len = len, f->src = src, f->seq = s->seq++, f->queued = t;
    memset(f->data, 0, 8);
    if (len) memcpy(f->data, data, (size_t)len);
    return 0;
}

static void start(wire_t *w, int64_t now) {   /* arbitration: lowest identifier, then first queued */
    int best = 0;
    for (int k = 1; k < w->n_pending; k++) {
        const frame_t *a = &w->pending[k], *b = &w->pending[best];
        if (a->id < b->id || (a->id == b->id && a->seq < b->seq)) best = k;
    }
    w->cur = w->pending[best];
    w->pending[best] = w->pending[--w->n_pending];
    w->busy = 1;
    w->cur_bits = w->bits_dlc[w->cur.len];
    w->end_ns = now + ((int64_t)w->cur_bits * 1000000000LL + w->bitrate / 2) / w->bitrate;
}

static inflight_t *first_inflight(wire_t *w) { return w->n_inflight ? &w->inflight[w->head] : NULL; }

static int push_inflight(wire_t *w, int64_t deliver, const frame_t *f) {
    if (w->head + w->n_inflight >= QUEUE_CAP) {   /* compact */
        memmove(w->inflight, w->inflight + w->head, (size_t)w->n_inflight * sizeof(inflight_t));
        w->head = 0;
        if (w->n_inflight >= QUEUE_CAP) return CBUS_OVERFLOW;
    }
    int k = w->head + w->n_inflight;   /* keep deliveries in time order, stable for equal times */
    while (k > w->head && w->inflight[k - 1].deliver > deliver) {
        w->inflight[k] = w->inflight[k - 1];
        k--;
    }
    w->inflight[k].deliver = deliver, w->inflight[k].f = *f;
    w->n_inflight++;
    return 0;
}

/* -- the drive (can_bus.cia402.DriveNode and its StateMachine) ---------------------------- */
static const int32_t STATE_BITS[N_STATES] = {0x00, 0x40, 0x21, 0x23, 0x27, 0x07, 0x0F, 0x08};
static const int32_t STATE_MASK[N_STATES] = {0x4F, 0x4F, 0x6F, 0x6F, 0x6F, 0x6F, 0x4F, 0x4F};

static int energised(int st) { return st == S_OE || st == S_QSA || st == S_FRA; }

static int decode_command(int cw) {
    if (cw & CW_FAULT_RESET) return C_NONE;
    if ((cw & 0x02) == 0x00) return C_DISABLE_VOLTAGE;
    if ((cw & 0x06) == 0x02) return C_QUICK_STOP;
    if ((cw & 0x07) == 0x06) return C_SHUTDOWN;
    if ((cw & 0x0F) == 0x07) return C_SWITCH_ON;
    return C_ENABLE;
}

static int state_of_statusword(int sw) {
    for (int st = 0; st < N_STATES; st++)
        if ((sw & STATE_MASK[st]) == STATE_BITS[st]) return st;
    return -1;
}

static void go(cbus_t *s, cbus_out_t *o, int i, int st) {
    node_t *n = &s->node[i];
    if (n->state != st) event(o, EV_NODE_STATE, i, 0, st, 0);
    n->state = st;
}

/* the transition table of cia402_states._TRANSITIONS; -1: none */
static int transition(int st, int cmd) {
    switch (st) {
    case S_SOD: return cmd == C_SHUTDOWN ? S_RTSO : -1;
    case S_RTSO:
        if (cmd == C_SWITCH_ON) return S_SO;
        if (cmd == C_ENABLE) return S_OE;
        if (cmd == C_DISABLE_VOLTAGE || cmd == C_QUICK_STOP) return S_SOD;
        return -1;
    case S_SO:
        if (cmd == C_ENABLE) return S_OE;
        if (cmd == C_SHUTDOWN) return S_RTSO;
        if (cmd == C_DISABLE_VOLTAGE || cmd == C_QUICK_STOP) return S_SOD;
        return -1;
    case S_OE:
        if (cmd == C_SWITCH_ON) return S_SO;
        if (cmd == C_SHUTDOWN) return S_RTSO;
        if (cmd == C_DISABLE_VOLTAGE) return S_SOD;
        if (cmd == C_QUICK_STOP) return S_QSA;
        return -1;
    case S_QSA: return cmd == C_DISABLE_VOLTAGE ? S_SOD : -1;
    }
    return -1;
}

static int holds(int st, int cmd) {   /* cia402_states._HOLDS */
    switch (st) {
    case S_SOD: return cmd == C_DISABLE_VOLTAGE || cmd == C_QUICK_STOP;
    case S_RTSO: return cmd == C_SHUTDOWN;
    case S_SO: return cmd == C_SWITCH_ON;
    case S_OE: return cmd == C_ENABLE;
    case S_QSA: return cmd == C_QUICK_STOP;
    }
    return 0;
}

/* StateMachine.controlword; 1 if it was the fault reset (transition 15) */
static int sm_controlword(cbus_t *s, cbus_out_t *o, int i, int cw) {
    node_t *n = &s->node[i];
    int edge = (cw & CW_FAULT_RESET) && !(n->sm_cw & CW_FAULT_RESET);
    n->sm_cw = cw;
    if (edge) {
        if (n->state == S_FAULT) { go(s, o, i, S_SOD); return 1; }
        return 0;
    }
    int cmd = decode_command(cw);
    if (cmd == C_NONE || n->state == S_NOT_READY || n->state == S_FRA || n->state == S_FAULT) return 0;
    if (n->state == S_QSA && cmd == C_ENABLE && 5 <= n->qs_option && n->qs_option <= 8) {
        go(s, o, i, S_OE);
        return 0;
    }
    int nxt = transition(n->state, cmd);
    if (nxt < 0) {
        if (!holds(n->state, cmd)) { n->invalid++; event(o, EV_NODE_INVALID, i, 0, 0, 0); }
        return 0;
    }
    go(s, o, i, nxt);
    if (nxt == S_QSA && n->qs_option == 0) go(s, o, i, S_SOD);
    return 0;
}

static int send_emcy(cbus_t *s, int i, int code, int reg) {
    node_t *n = &s->node[i];
    if (n->n_out >= OUTBOX_CAP) return CBUS_OVERFLOW;
    double v[MAX_SIGNALS] = {(double)code, (double)reg, 0.0, 0.0};
    frame_t *f = &n->out[n->n_out++];
    f->id = n->emcy.id, f->len = n->emcy.length;
    return encode(&n->emcy, v, f->data);
}

static int outbox(node_t *n, int id, const uint8_t *data, int len) {
    if (n->n_out >= OUTBOX_CAP) return CBUS_OVERFLOW;
    frame_t *f = &n->out[n->n_out++];
    f->id = id, f->len = len;
    memset(f->data, 0, 8);
    memcpy(f->data, data, (size_t)len);
    return 0;
}

static int error_register_for(int code) {   /* can_bus.protocol.error_register_for */
    if (code == 0) return 0;
    int reg = 0x01, hi = code >> 12;
    if (hi == 0x2) reg |= 0x02;
    else if (hi == 0x3) reg |= 0x04;
    else if (hi == 0x4) reg |= 0x08;
    else if ((code & 0xFF00) == 0x8100 || (code & 0xFF00) == 0x8200) reg |= 0x10;
    else if ((code & 0xFF00) == 0x7100 || (code & 0xFF00) == 0x8600) reg |= 0x20;
    else if (hi == 0xF) reg |= 0x80;
    return reg;
}

static int emcy(cbus_t *s, int i, int code) {
    node_t *n = &s->node[i];
    int reg = error_register_for(code);
    n->err_reg = reg, n->err_code = code;
    return send_emcy(s, i, code, reg);
}

static void start_quick_stop(node_t *n) {
    n->hold = n->act[KW_POSITION];
    double v = (n->mode == M_CSV && n->follows) ? n->sp_vel : 0.0;
    n->qs_set = v != 0.0;
    if (n->qs_set) n->qs_v0 = v, n->qs_t0_set = n->now_set, n->qs_t0 = n->now_ns;
}

static double quick_stop_velocity(const node_t *n) {
    if (!n->qs_set || !n->qs_t0_set || !n->now_set) return 0.0;
    double left = fabs(n->qs_v0) - n->qs_decel * (double)(n->now_ns - n->qs_t0) / 1e9;
    return left > 0 ? copysign(left, n->qs_v0) : 0.0;
}

static int raise_fault(cbus_t *s, cbus_out_t *o, int i, int code) {
    node_t *n = &s->node[i];
    if (energised(n->state)) n->hold = n->act[KW_POSITION];
    if (n->state != S_FRA && n->state != S_FAULT) go(s, o, i, S_FRA);
    return emcy(s, i, code);
}

static int communication_lost(cbus_t *s, cbus_out_t *o, int i, int code) {
    node_t *n = &s->node[i];
    if (n->abort_option == 1) return raise_fault(s, o, i, code);
    int rc = emcy(s, i, code);
    if (n->abort_option == 2) sm_controlword(s, o, i, 0x0000);
    else if (n->abort_option == 3) {
        if (n->state == S_OE) start_quick_stop(n);
        sm_controlword(s, o, i, 0x0002);
    }
    return rc;
}

static int controlword(cbus_t *s, cbus_out_t *o, int i, int cw) {
    node_t *n = &s->node[i];
    n->cw = cw;
    if (n->state == S_OE && decode_command(cw) == C_QUICK_STOP) start_quick_stop(n);
    if ((cw & CW_HALT) && !n->halted) n->hold = n->act[KW_POSITION];
    n->halted = (cw & CW_HALT) != 0;
    if (sm_controlword(s, o, i, cw)) {   /* fault reset: EMCY "error reset", register cleared */
        n->err_reg = 0, n->err_code = 0;
        return send_emcy(s, i, 0, 0);
    }
    return 0;
}

static void setpoint(cbus_t *s, cbus_out_t *o, int i, int index, double value) {
    node_t *n = &s->node[i];
    int mode = index == 0x60FF ? M_CSV : index == 0x6071 ? M_CST : M_CSP;
    if (mode != n->mode) {
        n->follows = 0, n->wrong_mode = 1;
        node_count(s, o, i, NC_WRONG_MODE);
        return;
    }
    n->wrong_mode = 0;
    double lo = -INFINITY, hi = INFINITY;
    if (index == 0x6071) lo = -n->max_torque, hi = n->max_torque;
    else if (index == 0x60FF && n->has_max_vel) lo = -n->max_vel, hi = n->max_vel;
    else if (index == 0x607A && n->has_pos_limits) lo = n->pos_lo, hi = n->pos_hi;
    double c = py_clip(value, lo, hi);
    n->clipped = c != value;
    if (index == 0x60FF) n->sp_vel = c;
    else if (index == 0x6071) n->sp_tor = c;
    else n->sp_pos = c;
    n->follows = 1;
}

static int apply_pending(cbus_t *s, cbus_out_t *o, int i) {
    node_t *n = &s->node[i];
    if (!n->has_pending) return 0;
    n->has_pending = 0;
    int rc = controlword(s, o, i, n->pend_cw);
    setpoint(s, o, i, n->pend_index, n->pend_value);
    return rc;
}

static void count_bad(cbus_t *s, cbus_out_t *o, int i, int counter, int id, const uint8_t *data, int len) {
    node_t *n = &s->node[i];
    s->node_counters[i][counter]++;
    if (counter == NC_NOT_OPERATIONAL) {   /* a PDO before NMT start is normal, not a bad frame */
        event(o, EV_NODE_COUNT, i, 0, counter, 0);
        return;
    }
    event_t *e = event(o, EV_NODE_BAD, i, n->now_ns, counter, id);
    e->has_t = n->now_set, e->len = len;
    memcpy(e->data, data, (size_t)len);
}

static int consume_rpdo(cbus_t *s, cbus_out_t *o, int i, int id, const uint8_t *data, int len, int64_t t) {
    node_t *n = &s->node[i];
    n->now_ns = t, n->now_set = 1;
    int k = -1;
    for (int r = 0; r < n->n_rpdo; r++)
        if (n->rpdo[r].id == id) k = r;
    if (k < 0) { count_bad(s, o, i, NC_NOT_FOR_NODE, id, data, len); return 0; }
    if (n->nmt != NMT_OP) { count_bad(s, o, i, NC_NOT_OPERATIONAL, id, data, len); return 0; }
    if (len != n->rpdo[k].length) { count_bad(s, o, i, NC_BAD_LENGTH, id, data, len); return 0; }
    double v[MAX_SIGNALS];
    if (decode(&n->rpdo[k], data, v)) { count_bad(s, o, i, NC_OUT_OF_RANGE, id, data, len); return 0; }
    double timeout_ms = n->rpdo_timer_ms[k];
    if (timeout_ms > 0) n->armed[k] = 1, n->deadline[k] = n->now_ns + (int64_t)nearbyint(timeout_ms * 1e6);
    else n->armed[k] = 0;
    n->has_pending = 1;
    n->pend_cw = (int)v[0];   /* the controlword is every RPDO's first signal */
    n->pend_value = v[n->setpoint_signal[k]];
    n->pend_index = n->setpoint_index[k];
    return n->rpdo_tt[k] >= 254 ? apply_pending(s, o, i) : 0;
}

static int watchdog(cbus_t *s, cbus_out_t *o, int i, int64_t t) {   /* 1: fired */
    node_t *n = &s->node[i];
    n->now_ns = t, n->now_set = 1;
    int expired = 0;
    for (int k = 0; k < 2; k++)
        if (n->armed[k] && t > n->deadline[k]) n->armed[k] = 0, expired = 1;
    if (!expired || n->state != S_OE) return 0;
    n->armed[0] = n->armed[1] = 0;
    node_count(s, o, i, NC_RPDO_TIMEOUT);
    event(o, EV_WATCHDOG, i, t, 0, 0);
    int rc = communication_lost(s, o, i, 0x8250);
    return rc < 0 ? rc : 1;
}

static int standstill(const node_t *n) { return fabs(n->act[KW_VELOCITY]) <= n->vel_window; }

static int target_reached(const node_t *n) {
    if (n->state != S_OE) return 0;
    if (n->cw & CW_HALT) return standstill(n);
    if (!n->follows) return 0;
    if (n->mode == M_CSV) return fabs(n->act[KW_VELOCITY] - n->sp_vel) <= n->vel_window;
    if (n->mode == M_CST) return fabs(n->act[KW_TORQUE] - n->sp_tor) <= n->tor_window;
    return fabs(n->act[KW_POSITION] - n->sp_pos) <= n->pos_window;
}

static int statusword(node_t *n) {
    int st = n->state, sw = STATE_BITS[st] | 0x200;
    if (n->voltage_present) sw |= 0x10;
    if (n->wrong_mode || n->saturated) sw |= 0x80;
    if (target_reached(n)) sw |= 0x400;
    if (n->clipped && st == S_OE) sw |= 0x800;
    if (st == S_OE && n->follows) sw |= 0x1000;
    n->statusword = sw;
    return sw;
}

static int produce_tpdo(cbus_t *s, cbus_out_t *o, int i) {
    node_t *n = &s->node[i];
    if (n->nmt != NMT_OP) return 0;
    double v[MAX_SIGNALS];
    int saturated = 0;
    for (int k = 0; k < n->tpdo.n; k++) {
        int kw = n->tpdo_object[k];
        if (kw < 0) { v[k] = (double)statusword(n); continue; }
        double x = n->act[kw], c = py_clip(x, n->tpdo.s[k].min, n->tpdo.s[k].max);
        saturated |= c != x;
        v[k] = c;
    }
    if (saturated) node_count(s, o, i, NC_TPDO_SATURATED);
    n->saturated = saturated;
    if (n->n_out >= OUTBOX_CAP) return CBUS_OVERFLOW;
    frame_t *f = &n->out[n->n_out++];
    f->id = n->tpdo.id, f->len = n->tpdo.length;
    return encode(&n->tpdo, v, f->data);
}

static int sync(cbus_t *s, cbus_out_t *o, int i) {
    node_t *n = &s->node[i];
    int rc = apply_pending(s, o, i);
    if (rc < 0) return rc;
    if (n->state != S_QSA) n->qs_set = 0;
    if (n->sampled == n->state) {   /* the automatic transitions 14 and 12 */
        if (n->state == S_FRA) go(s, o, i, S_FAULT);
        else if (n->state == S_QSA && 1 <= n->qs_option && n->qs_option <= 3 && standstill(n)
                 && quick_stop_velocity(n) == 0.0)
            go(s, o, i, S_SOD);
    }
    n->sampled = n->state;
    return produce_tpdo(s, o, i);
}

static void set_nmt(cbus_out_t *o, node_t *n, int i, int state) {
    if (n->nmt != state) event(o, EV_NODE_NMT, i, 0, state, 0);
    n->nmt = state;
}

static int boot(cbus_t *s, cbus_out_t *o, int i) {
    node_t *n = &s->node[i];
    uint8_t b = NMT_BOOT;
    set_nmt(o, n, i, NMT_PRE);
    if (n->state == S_NOT_READY) go(s, o, i, S_SOD);
    return outbox(n, 0x700 + n->node_id, &b, 1);
}

static int nmt(cbus_t *s, cbus_out_t *o, int i, int command, int node_id) {
    node_t *n = &s->node[i];
    if (node_id != 0 && node_id != n->node_id) return 0;
    int was_op = n->nmt == NMT_OP, rc = 0;
    if (command == 0x81) return CBUS_UNSUPPORTED;   /* reset node: a fresh dictionary, on the Python path */
    set_nmt(o, n, i, command == 0x01 ? NMT_OP : command == 0x02 ? NMT_STOPPED : command == 0x80 ? NMT_PRE : NMT_NONE);
    if (was_op && n->nmt != NMT_OP) rc = communication_lost(s, o, i, 0x8100);
    if (rc >= 0 && n->nmt == NMT_NONE) rc = boot(s, o, i);
    return rc;
}

/* An SDO request: the host's download of the modes of operation is the one the default
 * path sends (can_bus.sdo.serve and the 0x6060 hooks of DriveNode). */
static int serve_sdo(cbus_t *s, cbus_out_t *o, int i, const uint8_t *req, int len) {
    node_t *n = &s->node[i];
    if (n->nmt != NMT_PRE && n->nmt != NMT_OP) return 0;
    if (len != 8 || memcmp(req, n->mode_request, 4) != 0) return CBUS_UNSUPPORTED;
    int mode = (int8_t)req[4];
    uint8_t resp[8] = {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0};
    if (!(mode >= 1 && mode <= 31 && (n->supported >> (mode - 1) & 1))) {   /* abort: value range */
        uint8_t ab[8] = {0x80, 0x60, 0x60, 0x00, 0x30, 0x00, 0x09, 0x06};
        return outbox(n, 0x580 + n->node_id, ab, 8);
    }
    if (n->mode != mode) event(o, EV_NODE_MODE, i, 0, mode, 0);
    n->mode = mode;
    n->follows = 0;   /* the new mode needs its own setpoint first */
    return outbox(n, 0x580 + n->node_id, resp, 8);
}

static int node_receive(cbus_t *s, cbus_out_t *o, int i, int id, const uint8_t *data, int len, int64_t t) {
    node_t *n = &s->node[i];
    n->now_ns = t, n->now_set = 1;
    if (id == 0x000) {
        if (len != 2) { count_bad(s, o, i, NC_BAD_LENGTH, id, data, len); return 0; }
        int c = data[0];
        if (c != 0x01 && c != 0x02 && c != 0x80 && c != 0x81 && c != 0x82) {
            count_bad(s, o, i, NC_OUT_OF_RANGE, id, data, len);
            return 0;
        }
        return nmt(s, o, i, c, data[1]);
    }
    if (id == SYNC_ID) {
        if (len) { count_bad(s, o, i, NC_BAD_LENGTH, id, data, len); return 0; }
        return sync(s, o, i);
    }
    return consume_rpdo(s, o, i, id, data, len, t);
}

/* -- the host (can_bus.host_node.HostNode) --------------------------------------------- */
static const int32_t CW_FOR[N_STATES] = {0x06, 0x06, 0x0F, 0x0F, 0x0F, 0x02, 0x06, 0x06};
static const int32_t ENABLE_SEQUENCE[3] = {0x06, 0x07, 0x0F};

static int host_configure(cbus_t *s, int64_t t, int only) {   /* NMT start and the modes; only < 0: all */
    int rc = 0;
    if (only < 0) {
        uint8_t start_all[2] = {0x01, 0};
        for (int b = 0; b < s->n_buses && rc >= 0; b++) rc = queue(s, b, 0x000, start_all, 2, -1, t);
    } else {
        uint8_t start_one[2] = {0x01, (uint8_t)s->node[only].node_id};
        rc = queue(s, s->node[only].bus, 0x000, start_one, 2, -1, t);
    }
    for (int i = 0; i < s->n_drives && rc >= 0; i++)
        if (only < 0 || i == only) rc = queue(s, s->node[i].bus, 0x600 + s->node[i].node_id, s->node[i].mode_request,
                                              8, -1, t);
    return rc;
}

static int all_set(const int32_t *flags, int n) {
    for (int i = 0; i < n; i++)
        if (!flags[i]) return 0;
    return 1;
}

static void host_tpdo(cbus_t *s, cbus_out_t *o, int i, const uint8_t *data, int len, int64_t t) {
    host_t *h = &s->host;
    node_t *n = &s->node[i];
    double v[MAX_SIGNALS];
    if (len != n->tpdo.length || decode(&n->tpdo, data, v)) { host_count(s, o, HC_BAD_FRAMES); return; }
    for (int k = 0; k < n->n_feedback; k++) {
        double x = v[n->fb_signal[k]];
        h->values[n->fb_slot[k]] = x;
        if (n->fb_position[k]) h->position[i] = x;
    }
    int sw = (int)v[0];   /* the statusword is TPDO1's first signal */
    h->values[n->sw_slot] = (double)sw;
    int st = state_of_statusword(sw);
    if (st != h->state[i]) event(o, EV_HOST_STATE, i, t, st, 0);
    h->state[i] = st;
    h->tpdo_seen[i] = h->fresh[i] = 1;
}

static int host_receive(cbus_t *s, cbus_out_t *o, int id, const uint8_t *data, int len, int64_t t) {
    host_t *h = &s->host;
    int base = id & 0x780, node = id & 0x7F, i = -1;
    for (int k = 0; k < s->n_drives; k++)
        if (s->node[k].tpdo.id == id) { host_tpdo(s, o, k, data, len, t); return 0; }
    for (int k = 0; k < s->n_drives; k++)
        if (s->node[k].node_id == node) i = k;
    if (i < 0) { host_count(s, o, HC_UNKNOWN_FRAMES); return 0; }
    if (base == 0x700) {
        if (len != 1) { host_count(s, o, HC_BAD_FRAMES); return 0; }
        h->heartbeat_ns[i] = t;
        h->nmt_state[i] = data[0];
        if (h->heartbeat_lost[i]) h->heartbeat_lost[i] = 0, event(o, EV_HOST_HEARTBEAT, i, t, 1, 0);
        if (data[0] == NMT_BOOT) {
            h->booted[i] = 1;
            if (h->started) {   /* a drive rebooted: it needs its start and its mode again */
                host_count(s, o, HC_REBOOTS);
                h->mode_confirmed[i] = 0;
                return host_configure(s, t, i);
            }
            if (all_set(h->booted, s->n_drives)) { h->started = 1; return host_configure(s, t, -1); }
        }
        return 0;
    }
    if (base == 0x580) {
        int scs = len == 8 ? data[0] >> 5 : -1;
        if (scs != 4 && scs != 3 && scs != 2) { host_count(s, o, HC_BAD_FRAMES); return 0; }
        int index = data[1] | data[2] << 8;
        if (scs == 4) {
            int64_t code = (int64_t)data[4] | (int64_t)data[5] << 8 | (int64_t)data[6] << 16 | (int64_t)data[7] << 24;
            event(o, EV_HOST_SDO_ABORT, i, t, index, code);
        } else if (index == 0x6060) {
            h->mode_confirmed[i] = 1;
            if (h->cycles_enabled < 0 && all_set(h->mode_confirmed, s->n_drives)) h->cycles_enabled = 0;
        }
        return 0;
    }
    if (base == 0x080 && id != SYNC_ID) {
        event(o, EV_HOST_EMCY, i, t, len >= 2 ? (int64_t)(data[0] | data[1] << 8) : -1, 0);
        return 0;
    }
    host_count(s, o, HC_UNKNOWN_FRAMES);
    return 0;
}

static void check_heartbeats(cbus_t *s, cbus_out_t *o, int64_t t) {
    host_t *h = &s->host;
    if (!s->hb_consumer_ns) return;
    for (int i = 0; i < s->n_drives; i++)
        if (h->heartbeat_ns[i] >= 0 && !h->heartbeat_lost[i] && t - h->heartbeat_ns[i] > s->hb_consumer_ns) {
            h->heartbeat_lost[i] = 1;
            event(o, EV_HOST_HEARTBEAT, i, t, 0, 0);
            host_count(s, o, HC_HEARTBEAT_LOST);
        }
}

static double restart_ramp(host_t *h, int i, double value, double dt) {
    int st = h->state[i];
    if (st == S_OE) h->was_enabled[i] = 1;
    else if (h->was_enabled[i]) { h->restart[i] = 0.0; return 0.0; }
    double r = h->restart[i];
    if (isnan(r)) return value;
    double step = h->restart_accel * dt;
    r = fabs(value - r) <= step ? value : r + copysign(step, value - r);
    h->restart[i] = r == value ? NAN : r;
    return r;
}

/* the first half of HostNode.cycle: SYNC, the sensors; 1 if the host function is due */
static int cycle_start(cbus_t *s, const double *u, int64_t t) {
    host_t *h = &s->host;
    for (int b = 0; b < s->n_buses; b++)
        if (queue(s, b, SYNC_ID, NULL, 0, -1, t) < 0) return CBUS_OVERFLOW;
    for (int k = 0; k < h->n_sensors; k++) h->values[h->sensor_slot[k]] = u[h->sensor_in[k]];
    if (h->cycles_enabled < 0) return 0;
    return all_set(h->tpdo_seen, s->n_drives) ? 1 : 2;
}

/* the second half: every drive's RPDO */
static int cycle_finish(cbus_t *s, int64_t t, int called) {
    host_t *h = &s->host;
    if (called) h->calls++;
    int k = h->cycles_enabled;
    double dt = h->last_cycle_set ? (double)(t - h->last_cycle_ns) / 1e9 : 0.0;
    h->last_cycle_ns = t, h->last_cycle_set = 1;
    for (int i = 0; i < s->n_drives; i++) {
        node_t *n = &s->node[i];
        int cw;
        if (k < 3) cw = ENABLE_SEQUENCE[k];
        else if (h->fresh[i] && h->state[i] >= 0) cw = CW_FOR[h->state[i]];
        else cw = (int)h->cw[i];
        h->cw[i] = cw;
        h->fresh[i] = 0;
        double value = 0.0;
        if (n->commanded && h->calls) {
            value = h->setpoint[i];
            if (n->link_mode == M_CSV) value = restart_ramp(h, i, value, dt);
        } else if (n->position_mode) {
            value = isfinite(h->position[i]) ? h->position[i] : 0.0;
        }
        const message_t *m = &n->rpdo[n->link_mode == M_CSP ? 1 : 0];
        double v[MAX_SIGNALS] = {(double)cw, 0, 0, 0};
        v[n->host_sp_signal] = value;
        uint8_t data[8];
        if (encode(m, v, data) < 0) return CBUS_NAN;
        if (queue(s, n->bus, m->id, data, m->length, -1, t) < 0) return CBUS_OVERFLOW;
    }
    h->cycles_enabled = k + 1;
    return 0;
}

/* -- the network (can_bus.network.CanNetwork) ----------------------------------------- */
static int flush(cbus_t *s, int i, int64_t t) {
    node_t *n = &s->node[i];
    for (int k = 0; k < n->n_out; k++)
        if (queue(s, n->bus, n->out[k].id, n->out[k].data, n->out[k].len, i, t) < 0) return CBUS_OVERFLOW;
    n->n_out = 0;
    return 0;
}

static const char HEX[] = "0123456789ABCDEF";

/* printf's "%f" of a timestamp (>= 0), without printf: the double's exact value times 1e6,
 * rounded half to even as glibc rounds it, in 128-bit integers. Returns the length. */
int cbus_timestamp_text(double ts, char *out) {
    int e;
    double f = frexp(ts, &e);               /* ts = f 2^e, 0.5 <= f < 1 */
    int shift = 53 - e;                     /* ts = m 2^-shift, m < 2^53 */
    if (!(ts >= 0.0) || isinf(ts) || shift <= 0 || shift >= 120) return sprintf(out, "%f", ts);
    unsigned __int128 n = (unsigned __int128)(uint64_t)ldexp(f, 53) * 1000000u;
    unsigned __int128 q = n >> shift, r = n - (q << shift), half = (unsigned __int128)1 << (shift - 1);
    if (r > half || (r == half && (q & 1))) q++;
    uint64_t micro = (uint64_t)(q % 1000000u), whole = (uint64_t)(q / 1000000u);
    char digits[24];
    int k = 0, len = 0;
    do digits[k++] = (char)('0' + whole % 10), whole /= 10; while (whole);
    while (k) out[len++] = digits[--k];
    out[len++] = '.';
    for (int d = 5; d >= 0; d--, micro /= 10) out[len + d] = (char)('0' + micro % 10);
    return len + 6;
}

static void record(cbus_t *s, cbus_out_t *o, int bus, const frame_t *f, int64_t t) {
    int k = o->n_frames++;
    o->frame_t_ns[k] = t, o->frame_bus[k] = bus, o->frame_id[k] = f->id, o->frame_len[k] = f->len;
    memcpy(o->frame_data[k], f->data, 8);
    s->kinds[kind_of(f->id)]++;
    /* python-can's CanutilsLogWriter: a timestamp never goes back */
    double ts = (double)t / 1e9;
    if (!s->have_timestamp) s->last_timestamp = ts, s->have_timestamp = 1;
    if (ts < s->last_timestamp) ts = s->last_timestamp;
    char *p = o->text + o->text_len;
    *p++ = '(';
    p += cbus_timestamp_text(ts, p);
    memcpy(p, ") can", 5), p += 5;
    if (bus < 10) *p++ = (char)('0' + bus);
    else p += sprintf(p, "%d", bus);
    *p++ = ' ';
    for (int k = 8; k >= 0; k -= 4) *p++ = HEX[(f->id >> k) & 0xF];   /* %03X of an 11-bit ID */
    *p++ = '#';
    for (int b = 0; b < f->len; b++) *p++ = HEX[f->data[b] >> 4], *p++ = HEX[f->data[b] & 0xF];
    memcpy(p, " R\n", 3), p += 3;
    o->text_len = (int32_t)(p - o->text);
}

static int finish(cbus_t *s, cbus_out_t *o, int bus, int64_t t) {
    wire_t *w = &s->wire[bus];
    frame_t f = w->cur;
    w->busy = 0;
    w->frames++;
    w->bits += w->cur_bits;
    record(s, o, bus, &f, t);
    return push_inflight(w, t + w->latency_ns, &f);
}

static int to_drive(cbus_t *s, cbus_out_t *o, const double *u, int i, const frame_t *f, int64_t t) {
    node_t *n = &s->node[i];
    if (f->id == SYNC_ID) {
        for (int k = 0; k < n->n_actuals; k++) n->act[n->actual_kw[k]] = u[n->actual_in[k]];
        return node_receive(s, o, i, f->id, f->data, f->len, t);
    }
    if ((f->id & 0x780) == 0x600) return serve_sdo(s, o, i, f->data, f->len);
    return node_receive(s, o, i, f->id, f->data, f->len, t);
}

static int deliver(cbus_t *s, cbus_out_t *o, const double *u, int bus, const inflight_t *d) {
    const frame_t *f = &d->f;
    int64_t t = d->deliver, lat = t - f->queued;
    int kind = kind_of(f->id), rc = 0;
    if (lat > s->worst[kind]) s->worst[kind] = lat;
    if (f->src >= 0) return host_receive(s, o, f->id, f->data, f->len, t);
    int base = f->id & 0x780, node = f->id & 0x7F;
    int any = f->id == 0x000 || f->id == SYNC_ID;   /* NMT and SYNC go to the bus's drives, if any */
    for (int i = 0; i < s->n_drives && rc >= 0; i++) {
        node_t *n = &s->node[i];
        if (n->bus != bus) continue;
        int mine = f->id == 0x000 || f->id == SYNC_ID
                   || ((base == 0x200 || base == 0x300 || base == 0x600) && node == n->node_id);
        if (!mine) continue;
        any = 1;
        rc = to_drive(s, o, u, i, f, t);
        if (rc < 0) break;
        rc = flush(s, i, t);
        int k = base == 0x200 ? 0 : base == 0x300 ? 1 : -1;
        if (k >= 0 && k < n->n_rpdo && n->rpdo_tt[k] < 254) continue;   /* a synchronous RPDO waits for the SYNC */
        n->dirty = 1;
    }
    if (!any) s->unknown++;
    return rc;
}

static int heartbeats(cbus_t *s, int64_t t) {
    for (int i = 0; i < s->n_drives; i++) {
        node_t *n = &s->node[i];
        if (n->nmt == NMT_NONE) continue;
        uint8_t b = (uint8_t)n->nmt;
        if (queue(s, n->bus, 0x700 + n->node_id, &b, 1, i, t) < 0) return CBUS_OVERFLOW;
    }
    return 0;
}

/* the rest of an event after the control cycle: heartbeats, arbitration on idle buses */
static int event_tail(cbus_t *s, int64_t t) {
    if (s->has_hb && t == s->next_hb) {
        s->next_hb += s->hb_ns;
        if (heartbeats(s, t) < 0) return CBUS_OVERFLOW;
    }
    for (int b = 0; b < s->n_buses; b++)
        if (!s->wire[b].busy && s->wire[b].n_pending) start(&s->wire[b], t);
    return 0;
}

static int finish_cycle(cbus_t *s, int64_t t, int called) {
    int rc = cycle_finish(s, t, called);
    return rc < 0 ? rc : event_tail(s, t);
}

/* everything due at t; CBUS_HOST when the host function is to run first */
static int at(cbus_t *s, cbus_out_t *o, const double *u, int64_t t) {
    int rc = 0;
    for (int b = 0; b < s->n_buses && rc >= 0; b++)
        if (s->wire[b].busy && s->wire[b].end_ns == t) rc = finish(s, o, b, t);
    for (int b = 0; b < s->n_buses && rc >= 0; b++) {
        wire_t *w = &s->wire[b];
        inflight_t *d;
        while (rc >= 0 && (d = first_inflight(w)) != NULL && d->deliver <= t) {
            inflight_t copy = *d;
            w->head++, w->n_inflight--;
            rc = deliver(s, o, u, b, &copy);
        }
    }
    if (rc < 0) return rc;
    if (t == s->next_cycle) {
        s->next_cycle += s->period_ns;
        for (int i = 0; i < s->n_drives; i++) {   /* the watchdogs, on the cycle clock */
            int fired = watchdog(s, o, i, t);
            if (fired < 0) return fired;
            if (fired) {
                if (flush(s, i, t) < 0) return CBUS_OVERFLOW;
                s->node[i].dirty = 1;
            } else if (s->node[i].state == S_QSA) {
                s->node[i].dirty = 1;   /* the stop ramp runs on the drive's clock */
            }
        }
        check_heartbeats(s, o, t);
        int due = cycle_start(s, u, t);
        if (due < 0) return due;
        if (due == 1) { s->resume = 1, s->resume_t = t; return CBUS_HOST; }
        if (due == 2) return finish_cycle(s, t, 0);
    }
    return event_tail(s, t);
}

static void outputs(cbus_t *s, const double *u, double *y) {
    int n = s->n_drives;
    for (int i = 0; i < n; i++) {
        node_t *d = &s->node[i];
        if (!d->dirty) continue;
        d->dirty = 0;
        int st = d->state, active = 0;
        double target = 0.0;
        if (energised(st)) {   /* DriveNode.command */
            active = d->mode == d->link_mode;
            double sp;
            if (st == S_OE && !(d->cw & CW_HALT))
                sp = d->follows ? (d->mode == M_CSV ? d->sp_vel : d->mode == M_CST ? d->sp_tor : d->sp_pos)
                                : (d->mode == M_CSP ? d->hold : 0.0);
            else if (st == S_QSA && d->mode == M_CSV)
                sp = quick_stop_velocity(d);
            else
                sp = d->mode == M_CSP ? d->hold : 0.0;
            if (active) target = sp;
        }
        d->hold_output = !active && d->position_mode;
        if (s->interpolate && active) d->from = y[i], d->to = target, d->t_from = s->now;
        else y[i] = d->from = d->to = target;
        y[n + i] = st == S_OE ? 1.0 : 0.0;
    }
    if (s->interpolate)
        for (int i = 0; i < n; i++) {
            node_t *d = &s->node[i];
            double frac = py_clip((double)(s->now - d->t_from) / (double)s->period_ns, 0.0, 1.0);
            if (d->from != d->to) y[i] = d->from + (d->to - d->from) * frac;
        }
    for (int i = 0; i < n; i++)
        if (s->node[i].hold_output) y[i] = s->node[i].pos_in >= 0 ? u[s->node[i].pos_in] : 0.0;
}

static int room(const cbus_out_t *o) { return o->n_frames < OUT_CAP - OUT_MARGIN && o->n_events < OUT_CAP - OUT_MARGIN; }

static void clear(cbus_out_t *o) { o->n_frames = o->n_events = o->text_len = o->error = 0; }

/* Power on: every drive boots, its boot-up frame queued at t0. */
int cbus_boot(cbus_t *s, cbus_out_t *o, const double *u, double *y) {
    clear(o);
    for (int i = 0; i < s->n_drives; i++) {
        int rc = boot(s, o, i);
        if (rc >= 0) rc = flush(s, i, s->t0);
        if (rc < 0) return rc;
        s->node[i].dirty = 1;
    }
    outputs(s, u, y);
    return CBUS_DONE;
}

/* Advance to end_ns. CBUS_HOST: the host function is due (Python runs it, writes the
 * setpoints and calls again); CBUS_FULL: drain the out struct and call again. The out
 * struct fills over calls until Python drains and clears it (cbus_clear). */
int cbus_run(cbus_t *s, cbus_out_t *o, const double *u, double *y, int64_t end_ns) {
    if (s->resume) {
        s->resume = 0;
        int rc = finish_cycle(s, s->resume_t, 1);
        if (rc < 0) return rc;
    }
    for (;;) {
        int64_t t = s->next_cycle;
        if (s->has_hb && s->next_hb < t) t = s->next_hb;
        for (int b = 0; b < s->n_buses; b++) {
            wire_t *w = &s->wire[b];
            if (w->busy && w->end_ns < t) t = w->end_ns;
            if (w->n_inflight && w->inflight[w->head].deliver < t) t = w->inflight[w->head].deliver;
        }
        if (t >= end_ns) break;
        if (!room(o)) return CBUS_FULL;
        int rc = at(s, o, u, t);
        if (o->error) return o->error;
        if (rc != 0) return rc;
    }
    s->now = end_ns;
    outputs(s, u, y);
    return CBUS_DONE;
}

/* -- configuration -------------------------------------------------------------------- */
void cbus_init(cbus_t *s, int n_drives, int n_buses, int64_t bitrate, int64_t latency_ns, const int32_t *bits_dlc,
               int64_t period_ns, int64_t hb_ns, int64_t hb_consumer_ns, int interpolate, int64_t t0,
               double restart_accel) {
    memset(s, 0, sizeof *s);
    s->n_drives = n_drives, s->n_buses = n_buses, s->interpolate = interpolate;
    s->period_ns = period_ns, s->hb_ns = hb_ns, s->hb_consumer_ns = hb_consumer_ns;
    s->t0 = s->now = s->next_cycle = t0;
    s->has_hb = hb_ns != 0, s->next_hb = t0 + hb_ns;
    for (int k = 0; k < N_KINDS; k++) s->worst[k] = -1;
    for (int b = 0; b < n_buses; b++) {
        s->wire[b].bitrate = bitrate, s->wire[b].latency_ns = latency_ns;
        memcpy(s->wire[b].bits_dlc, bits_dlc, sizeof s->wire[b].bits_dlc);
    }
    host_t *h = &s->host;
    h->cycles_enabled = -1, h->restart_accel = restart_accel;
    for (int k = 0; k < MAX_VALUES; k++) h->values[k] = NAN;
    for (int i = 0; i < MAX_DRIVES; i++) {
        h->state[i] = h->nmt_state[i] = -1;
        h->heartbeat_ns[i] = -1;
        h->position[i] = h->restart[i] = NAN;
    }
}

/* which: 0 RPDO1, 1 RPDO2, 2 TPDO1, 3 EMCY; per signal offset, size, signed, scale (0:
 * identity), lo, hi, min, max */
void cbus_message(cbus_t *s, int i, int which, int id, int length, int n, const int32_t *layout,
                  const double *ranges) {
    node_t *d = &s->node[i];
    message_t *m = which == 0 ? &d->rpdo[0] : which == 1 ? &d->rpdo[1] : which == 2 ? &d->tpdo : &d->emcy;
    m->id = id, m->length = length, m->n = n;
    for (int k = 0; k < n; k++) {
        signal_t *g = &m->s[k];
        g->offset = layout[3 * k], g->size = layout[3 * k + 1], g->is_signed = layout[3 * k + 2];
        g->scale = ranges[5 * k], g->lo = ranges[5 * k + 1], g->hi = ranges[5 * k + 2];
        g->min = ranges[5 * k + 3], g->max = ranges[5 * k + 4];
    }
    if (which == 1) d->n_rpdo = 2;
    else if (which == 0 && d->n_rpdo == 0) d->n_rpdo = 1;
}

/* ints: node_id, bus, link_mode, default mode, supported modes (bit m-1), position mode,
 * commanded, setpoint signal and object of RPDO1 and RPDO2, the host's setpoint signal,
 * pos_in, sw_slot, n_actuals, n_feedback, then n_actuals (keyword, input), n_feedback
 * (signal, slot, is position) and per TPDO signal its keyword (-1: statusword) */
void cbus_drive(cbus_t *s, int i, const int32_t *ints, const uint8_t *mode_request) {
    node_t *d = &s->node[i];
    const int32_t *p = ints;
    d->node_id = *p++, d->bus = *p++, d->link_mode = *p++, d->mode = *p++, d->supported = *p++;
    d->position_mode = *p++, d->commanded = *p++;
    d->setpoint_signal[0] = *p++, d->setpoint_index[0] = *p++, d->setpoint_signal[1] = *p++;
    d->setpoint_index[1] = *p++, d->host_sp_signal = *p++, d->pos_in = *p++, d->sw_slot = *p++;
    d->n_actuals = *p++, d->n_feedback = *p++;
    for (int k = 0; k < d->n_actuals; k++) d->actual_kw[k] = *p++, d->actual_in[k] = *p++;
    for (int k = 0; k < d->n_feedback; k++) d->fb_signal[k] = *p++, d->fb_slot[k] = *p++, d->fb_position[k] = *p++;
    for (int k = 0; k < d->tpdo.n; k++) d->tpdo_object[k] = *p++;
    memcpy(d->mode_request, mode_request, 8);
    d->nmt = NMT_NONE, d->state = S_NOT_READY, d->sampled = -1, d->voltage_present = 1;
    d->dirty = 1;
}

/* The dictionary entries the path reads, from the Python node's dictionary (after the
 * FMUs' values are copied in): see can_bus.compiled.DICTIONARY. */
void cbus_dictionary(cbus_t *s, int i, const double *v) {
    node_t *d = &s->node[i];
    d->abort_option = (int)v[0], d->qs_option = (int)v[1];
    d->rpdo_tt[0] = (int)v[2], d->rpdo_timer_ms[0] = v[3], d->rpdo_tt[1] = (int)v[4], d->rpdo_timer_ms[1] = v[5];
    d->vel_window = v[6], d->pos_window = v[7], d->tor_window = v[8], d->qs_decel = v[9];
    d->max_torque = v[10], d->has_max_vel = !isnan(v[11]), d->max_vel = v[11];
    d->has_pos_limits = !isnan(v[12]), d->pos_lo = v[12], d->pos_hi = v[13];
}

void cbus_sensors(cbus_t *s, int n, const int32_t *inputs, const int32_t *slots) {
    s->host.n_sensors = n;
    for (int k = 0; k < n; k++) s->host.sensor_in[k] = inputs[k], s->host.sensor_slot[k] = slots[k];
}

/* Arrays Python reads and writes in place. */
double *cbus_host_values(cbus_t *s) { return s->host.values; }
double *cbus_host_setpoint(cbus_t *s) { return s->host.setpoint; }
int64_t *cbus_host_heartbeat_ns(cbus_t *s) { return s->host.heartbeat_ns; }

/* Figures for the report: per bus frames, bits; unknown frames; per kind count and worst latency. */
void cbus_figures(const cbus_t *s, int64_t *out) {
    for (int b = 0; b < MAX_BUSES; b++) out[2 * b] = s->wire[b].frames, out[2 * b + 1] = s->wire[b].bits;
    out[4] = s->unknown;
    for (int k = 0; k < N_KINDS; k++) out[5 + k] = s->kinds[k], out[5 + N_KINDS + k] = s->worst[k];
}

int cbus_limits(int32_t *out) {   /* for the Python side's checks */
    out[0] = MAX_DRIVES, out[1] = MAX_BUSES, out[2] = MAX_SIGNALS, out[3] = MAX_VALUES, out[4] = MAX_SENSORS;
    out[5] = MAX_ACTUALS, out[6] = OUT_CAP;
    return 7;
}

int64_t cbus_resume_t(const cbus_t *s) { return s->resume_t; }
int64_t cbus_now(const cbus_t *s) { return s->now; }

/* -- a host function in C ------------------------------------------------------------ */
void cbus_host_setpoints(cbus_t *s, int n, const int32_t *link, const double *lo, const double *hi) {
    host_t *h = &s->host;
    h->n_results = n;
    for (int k = 0; k < n; k++) h->result_link[k] = link[k];
    for (int i = 0; i < s->n_drives; i++) h->lo[i] = lo[i], h->hi[i] = hi[i];
}

/* HostNode._run_function once the function returned x: a value that is not finite keeps
 * the last setpoint, one out of its link's range is clipped, each counted */
void cbus_host_result(cbus_t *s, const double *x) {
    host_t *h = &s->host;
    h->function_calls++;
    for (int k = 0; k < h->n_results; k++) {
        double v = x[k];
        int j = h->result_link[k];
        if (!isfinite(v)) {
            h->not_finite++;
            continue;
        }
        if (!(h->lo[j] <= v && v <= h->hi[j])) {
            h->clipped++;
            v = v < h->lo[j] ? h->lo[j] : h->hi[j];
        }
        h->setpoint[j] = v;
    }
}

/* the function's calls, values not finite and values clipped since the last call */
void cbus_host_counts(cbus_t *s, int64_t *out) {
    host_t *h = &s->host;
    out[0] = h->function_calls, out[1] = h->not_finite, out[2] = h->clipped;
    h->function_calls = h->not_finite = h->clipped = 0;
}
void cbus_clear(cbus_out_t *o) { clear(o); }
size_t cbus_event_size(void) { return sizeof(event_t); }
int32_t *cbus_out_counts(cbus_out_t *o) { return &o->n_frames; }   /* n_frames, n_events, text_len, error */
event_t *cbus_out_events(cbus_out_t *o) { return o->events; }
char *cbus_out_text(cbus_out_t *o) { return o->text; }

void cbus_out_frames(cbus_out_t *o, void **out) {
    out[0] = o->frame_t_ns, out[1] = o->frame_bus, out[2] = o->frame_id, out[3] = o->frame_len;
    out[4] = o->frame_data;
}

/* A drive's cyclic dictionary values, for the Python node's dictionary (CompiledBus.pull):
 * controlword, statusword, target velocity, torque, position, the four actual values,
 * error register, error code. */
void cbus_node_values(const cbus_t *s, int i, double *out) {
    const node_t *n = &s->node[i];
    double v[] = {n->cw, n->statusword, n->sp_vel, n->sp_tor, n->sp_pos, n->act[0], n->act[1], n->act[2], n->act[3],
                  n->err_reg, n->err_code};
    memcpy(out, v, sizeof v);
}
