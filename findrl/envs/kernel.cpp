// FindEnv's per-row logic as one loop over the batch (env.compiled; see findrl/envs/kernel.py).
//
// Each function here does, row by row, what the tensor code of findrl/envs/dynamics.py,
// sampler.py (_draw_all) and perception_errors.py (HeardMoves) does over the batch, with the
// same arithmetic (float32 sums and comparisons, integer truncation) and the same random
// numbers: every draw is one at::rand call on the env's generator, of the size and at the point
// where the tensor code makes it (a draw of rows counts the rows first), so that the stream and
// the rollouts are bit for bit those of the tensor code (tests/test_env_kernel.py).
#include <torch/extension.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

namespace {

// Col of findrl/envs/state.py (kernel.py checks the names and their order).
enum Col : int64_t {
  TARGET = 0, TARGET_LOC, ELD_KNOWS, INTENDED, HEL_OT, HEL_LOC, HEL_SHOWN, OT_GIVEN, L_GIVEN,
  B_OT, B_L, B_O, ELD_ACTION, ELD_DA, TURN, REV_OT, REV_L, REV_O, OT_HEARD, L_HEARD, LAST_HEL,
  LAST_LOC, N_COLS
};
// HelAction and EldAction of findrl/task/spec.py (checked by kernel.py).
constexpr int64_t H_REQUEST_OT = 1, H_REQUEST_L = 2, H_VERIFY_OT = 3, H_VERIFY_L = 4,
                  H_VERIFY_O = 5, H_NEGATE = 8;
constexpr int64_t E_AFFIRM = 5, E_NEGATE = 6;
constexpr int64_t N_FACTS = 14;
constexpr int64_t N_BELIEFS = 3;

std::vector<int64_t> longs(const at::Tensor& t) {
  auto c = t.to(at::kLong).contiguous();
  return std::vector<int64_t>(c.data_ptr<int64_t>(), c.data_ptr<int64_t>() + c.numel());
}

std::vector<float> floats(const at::Tensor& t) {
  auto c = t.to(at::kFloat).contiguous();
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

// Fetch a row of ``n`` floats into the cache ahead of its use.
inline void prefetch_row(const float* p, int64_t n) {
  for (int64_t i = 0; i < n; i += 16) __builtin_prefetch(p + i);
}

inline int64_t match(int64_t x, int64_t target) { return x < 0 ? 0 : (x == target ? 1 : 2); }

// The first index of the largest pref[i] + u[i] (torch's argmax of a float32 sum).
inline int64_t argmax_sum(const int64_t* pref, const float* u, int64_t n) {
  int64_t best = 0;
  float top = static_cast<float>(pref[0]) + u[0];
  for (int64_t i = 1; i < n; ++i) {
    float v = static_cast<float>(pref[i]) + u[i];
    if (v > top) {
      top = v;
      best = i;
    }
  }
  return best;
}

class Kernel {
 public:
  // ints: n_obj, n_loc, K (state width), n_da, n_act, obs_dim, n_pairs, max_turns,
  //       belief_size, k (DAs per action), argmax (0/1), realistic (0/1)
  // tables: pair_action, pair_uses_loc, closed, gives_ot, gives_l, radix (14), eld_da_list
  //         (n_act, k), score_fresh (n_obj, n_obj), score_shown, obs_table (float), mask_table
  //         (4, P, bool)
  // reals: knows_prob, r_success, r_failure, r_step
  Kernel(std::vector<int64_t> ints, std::vector<at::Tensor> tables, std::vector<double> reals) {
    TORCH_CHECK(ints.size() == 12 && tables.size() == 11 && reals.size() == 4,
                "findrl kernel: wrong number of arguments");
    n_obj = ints[0], n_loc = ints[1], K = ints[2], n_da = ints[3], n_act = ints[4];
    obs_dim = ints[5], n_pairs = ints[6], max_turns = ints[7], belief_size = ints[8];
    k_da = ints[9], argmax = ints[10] != 0, realistic = ints[11] != 0;
    pair_action = longs(tables[0]), pair_uses_loc = longs(tables[1]), closed = longs(tables[2]);
    gives_ot = longs(tables[3]), gives_l = longs(tables[4]), radix = longs(tables[5]);
    eld_da_list = longs(tables[6]), score_fresh = longs(tables[7]);
    score_shown = longs(tables[8]);
    obs_table = tables[9].to(at::kFloat).contiguous();
    mask_table = tables[10].to(at::kBool).contiguous();
    TORCH_CHECK(radix.size() == N_FACTS, "findrl kernel: expected 14 radix digits");
    knows_prob = static_cast<float>(reals[0]);
    r_success = static_cast<float>(reals[1]);
    r_failure = static_cast<float>(reals[2]);
    r_step = static_cast<float>(reals[3]);
    pl_at = N_COLS, seen_at = N_COLS + n_obj, elim_at = N_COLS + n_obj + n_loc;
    shown_at = N_COLS + n_obj + 2 * n_loc;
    TORCH_CHECK(shown_at + n_obj == K, "findrl kernel: state width ", K, " is not the world's");
  }

  // HeardMoves' tables (perception errors): cdf (n_flat, w), heard_id (w + 1), carries
  // (n_flat, 2), sub and lost (n_flat, 2).
  void set_hearing(at::Tensor cdf, at::Tensor heard_id, at::Tensor carries, at::Tensor sub,
                   at::Tensor lost, int64_t hearing_n_da) {
    h_width = cdf.size(1);
    h_cdf = floats(cdf), h_heard = longs(heard_id), h_carries = longs(carries);
    h_sub = floats(sub), h_lost = floats(lost), h_n_da = hearing_n_da;
    h_rows = cdf.size(0);
  }

  void check_state(const at::Tensor& state) const {
    TORCH_CHECK(state.scalar_type() == at::kShort && state.dim() == 2 && state.size(1) == K &&
                    state.is_contiguous(),
                "findrl kernel: state must be a contiguous int16 (n, ", K, ") tensor");
  }

  // HEL's move (WorldDynamics._hel_move with _look and _take_out), in place on ``state``.
  // Returns HEL's action and the key of the simulator's facts (facts_of gives them back).
  std::vector<at::Tensor> hel_move(at::Tensor state, at::Tensor pair, at::Generator gen,
                                   bool key_int32) {
    check_state(state);
    const int64_t n = state.size(0);
    TORCH_CHECK(pair.scalar_type() == at::kLong && pair.numel() == n && pair.is_contiguous(),
                "findrl kernel: action must be a contiguous int64 (n,) tensor");
    int16_t* S = state.data_ptr<int16_t>();
    const int64_t* P = pair.data_ptr<int64_t>();
    int64_t n_look = 0, n_vo = 0;
    for (int64_t b = 0; b < n; ++b) {
      TORCH_CHECK(P[b] >= 0 && P[b] < n_pairs, "action ", P[b], " out of range [0, ", n_pairs,
                  ")");
      int64_t a = pair_action[P[b]];
      n_look += (a == H_VERIFY_L || a == H_VERIFY_O);
      n_vo += (a == H_VERIFY_O);
    }
    at::Tensor u_look, u_take;
    if (n_look) {  // _look's draw, then _take_out's
      u_look = at::rand({n_look, n_loc}, gen);
      u_take = at::rand({n_vo, n_obj}, gen);
    }
    at::Tensor act = at::empty({n}, at::kLong);
    at::Tensor key = at::empty({n}, key_int32 ? at::kInt : at::kLong);
    int64_t* A = act.data_ptr<int64_t>();
    int32_t* K32 = key_int32 ? key.data_ptr<int32_t>() : nullptr;
    int64_t* K64 = key_int32 ? nullptr : key.data_ptr<int64_t>();
    int64_t f[N_FACTS];
    const float* UL = n_look ? u_look.data_ptr<float>() : nullptr;
    const float* UT = n_vo ? u_take.data_ptr<float>() : nullptr;
    std::vector<int64_t> pref(std::max(n_loc, n_obj));
    std::vector<char> occupied(n_loc);
    std::vector<float> val(n_obj);
    int64_t li = 0, vi = 0;
    for (int64_t b = 0; b < n; ++b) {
      int16_t* s = S + b * K;
      const int64_t p = P[b], a = pair_action[p];
      A[b] = a;
      const bool vot = a == H_VERIFY_OT, vl = a == H_VERIFY_L, vo = a == H_VERIFY_O;
      const bool looks = vl || vo;
      int64_t hel_ot = a == H_REQUEST_OT ? -1 : s[HEL_OT];
      int64_t hel_loc = a == H_REQUEST_L ? -1 : s[HEL_LOC];
      int64_t hel_shown = s[HEL_SHOWN];
      if (looks) {  // _look
        const int64_t hl0 = s[HEL_LOC];
        const bool unusable = hl0 < 0 || s[elim_at + std::max<int64_t>(hl0, 0)] != 0;
        std::fill(occupied.begin(), occupied.end(), 0);
        for (int64_t o = 0; o < n_obj; ++o) occupied[s[pl_at + o]] = 1;
        for (int64_t l = 0; l < n_loc; ++l)
          pref[l] = (s[seen_at + l] == 0) * 2 + (occupied[l] && vo) * 4;
        const int64_t pick = argmax_sum(pref.data(), UL + li * n_loc, n_loc);
        ++li;
        int64_t shown = (unusable && pick != hl0) ? -1 : s[HEL_SHOWN];
        const int64_t nl = unusable ? pick : hl0;
        int64_t obj = -1;
        if (vo) {  // _take_out
          const int64_t ot_c = std::max<int64_t>(s[HEL_OT], 0);
          const float* u = UT + vi * n_obj;
          ++vi;
          bool any = false;
          for (int64_t o = 0; o < n_obj; ++o) {
            const bool at_loc = s[pl_at + o] == nl;
            any |= at_loc;
            const int64_t score = s[shown_at + o] == 0 ? score_fresh[ot_c * n_obj + o]
                                                       : score_shown[ot_c * n_obj + o];
            val[o] = at_loc ? static_cast<float>(score) + u[o] : -1.0f;
          }
          int64_t best = 0;
          for (int64_t o = 1; o < n_obj; ++o)
            if (val[o] > val[best]) best = o;
          obj = any ? best : -1;
          shown = obj;
        }
        s[seen_at + nl] = 1;
        if (obj >= 0) s[shown_at + obj] = 1;
        hel_loc = nl;
        hel_shown = shown;
      }
      const int64_t loc = std::max<int64_t>(hel_loc, 0);
      const bool absent = hel_loc >= 0 && s[seen_at + loc] != 0 && hel_ot >= 0 &&
                          s[pl_at + std::max<int64_t>(hel_ot, 0)] != hel_loc;
      const bool neg_absent = a == H_NEGATE && absent;
      const bool about_loc = looks || neg_absent;
      const int64_t target = s[TARGET];
      int64_t intended = s[INTENDED];
      const int64_t no_ref = intended < 0;
      const int64_t loc_match = (1 + no_ref) + ((hel_loc != intended) || no_ref);
      f[0] = p;
      f[1] = loc_match * pair_uses_loc[p];
      f[2] = match(hel_ot, target) * (vot || vo);
      f[3] = match(hel_shown, target) * vo;
      f[4] = neg_absent;
      f[5] = about_loc && hel_loc == s[TARGET_LOC];
      f[6] = vl && !closed[loc];
      f[7] = s[B_OT], f[8] = s[B_L], f[9] = s[B_O], f[10] = s[ELD_ACTION], f[11] = s[ELD_DA];
      f[12] = s[OT_GIVEN], f[13] = s[L_GIVEN];
      int64_t k = 0;
      for (int64_t i = 0; i < N_FACTS; ++i) k += f[i] * radix[i];
      if (K32)
        K32[b] = static_cast<int32_t>(k);
      else
        K64[b] = k;
      if (neg_absent) {  // HEL's "not here"
        s[elim_at + loc] = 1;
        if (intended == hel_loc) intended = -1;
        hel_loc = -1;
        hel_shown = -1;
      }
      s[INTENDED] = intended, s[HEL_OT] = hel_ot, s[HEL_LOC] = hel_loc;
      s[HEL_SHOWN] = hel_shown;
      s[LAST_HEL] = a, s[LAST_LOC] = (about_loc && !neg_absent) ? loc : -1;
    }
    return {act, key};
  }

  // The simulator's feature codes (n, 16) of move keys (WorldDynamics._move_codes of their
  // facts), the blocks in ``set_codes``' order.
  at::Tensor move_codes(at::Tensor key) {
    TORCH_CHECK(code_order.size() == 16, "findrl kernel: set_codes first");
    at::Tensor f = facts_of(key);
    const int64_t n = f.size(0);
    at::Tensor codes = at::empty({n, 16}, at::kLong);
    const int64_t* F = f.data_ptr<int64_t>();
    int64_t* C = codes.data_ptr<int64_t>();
    int64_t c[16];
    for (int64_t b = 0; b < n; ++b) {
      const int64_t* x = F + b * N_FACTS;
      const int64_t pair = x[0], loc_match = x[1], ot_match = x[2], shown_match = x[3];
      const bool neg_absent = x[4], at_target_loc = x[5], touch = x[6];
      const int64_t a = pair_action[pair];
      const bool vot = a == H_VERIFY_OT, vl = a == H_VERIFY_L, vo = a == H_VERIFY_O;
      const int64_t pointing = pointing_of[a];
      const int64_t held = vot ? ot_match : shown_match;
      const bool about_loc = vl || vo || neg_absent;
      // our order: beliefs (3), hel_action, hel_da, pointing_kind, pointing_match, ho_action,
      // ho_match, hel_ot, loc_has_target, shown_is_target, eld_prev_action, eld_prev_da,
      // ot_given, l_given
      c[0] = x[7], c[1] = x[8], c[2] = x[9];
      c[3] = a, c[4] = pair_da[pair], c[5] = pointing;
      c[6] = pointing == P_LOCATION ? loc_match : M_NONE;
      c[7] = touch ? HO_TOUCH : ho_of[a];
      c[8] = vl ? loc_match : held;
      c[9] = (vot || vo) ? (ot_match == 1 ? OT_TARGET : OT_OTHER) : OT_NONE;
      c[10] = about_loc ? (at_target_loc ? SEEN_YES : SEEN_NO) : SEEN_NONE;
      c[11] = held;
      c[12] = x[10], c[13] = x[11], c[14] = x[12], c[15] = x[13];
      for (int64_t i = 0; i < 16; ++i) C[b * 16 + i] = c[code_order[i]];
    }
    return codes;
  }

  // For move_codes: the pairs' DA, each HEL action's pointing kind and H-O code, the enum
  // values it uses (PointingKind.location, Match.none, HO touch, OtCode none/target/other,
  // Seen none/yes/no) and, per feature block, its index in our order.
  void set_codes(at::Tensor pair_da_, at::Tensor pointing_of_, at::Tensor ho_of_,
                 std::vector<int64_t> values, std::vector<int64_t> order) {
    TORCH_CHECK(values.size() == 9 && order.size() == 16, "findrl kernel: set_codes arguments");
    pair_da = longs(pair_da_), pointing_of = longs(pointing_of_), ho_of = longs(ho_of_);
    P_LOCATION = values[0], M_NONE = values[1], HO_TOUCH = values[2], OT_NONE = values[3];
    OT_TARGET = values[4], OT_OTHER = values[5], SEEN_NONE = values[6], SEEN_YES = values[7];
    SEEN_NO = values[8];
    code_order = order;
  }

  // For shifted_logits: the logit row of each (value, distribution) (V * D, the row past the
  // logits, n_out, an -inf pad).
  void set_dists(at::Tensor dist_logit, int64_t n_values, int64_t n_dists, int64_t n_out) {
    dists = longs(dist_logit), d_values = n_values, d_dists = n_dists, d_out = n_out;
    TORCH_CHECK(static_cast<int64_t>(dists.size()) == n_values * n_dists,
                "findrl kernel: set_dists: one logit row per (value, distribution)");
  }

  // SimulatorSampler._tables up to the exponentials: the logits (m, n_out) of each
  // distribution as (V, D, m), -inf pads, less each distribution's largest (x - x.amax(0)).
  at::Tensor shifted_logits(at::Tensor logits) {
    TORCH_CHECK(d_values > 0, "findrl kernel: set_dists first");
    at::Tensor L = logits.to(at::kFloat).contiguous();
    TORCH_CHECK(L.dim() == 2 && L.size(1) == d_out, "findrl kernel: logits (m, ", d_out, ")");
    const int64_t m = L.size(0), V = d_values, D = d_dists;
    at::Tensor out = at::empty({V, D, m}, at::kFloat);
    const float* X = L.data_ptr<float>();
    float* O = out.data_ptr<float>();
    const float ninf = -std::numeric_limits<float>::infinity();
    for (int64_t v = 0; v < V; ++v)
      for (int64_t d = 0; d < D; ++d) {
        const int64_t row = dists[v * D + d];
        float* o = O + (v * D + d) * m;
        if (row == d_out) {
          for (int64_t x = 0; x < m; ++x) o[x] = ninf;
        } else {
          for (int64_t x = 0; x < m; ++x) o[x] = X[x * d_out + row];
        }
      }
    std::vector<float> top(D * m, ninf);
    for (int64_t v = 0; v < V; ++v)
      for (int64_t i = 0; i < D * m; ++i) top[i] = std::max(top[i], O[v * D * m + i]);
    for (int64_t v = 0; v < V; ++v)
      for (int64_t i = 0; i < D * m; ++i) O[v * D * m + i] -= top[i];
    return out;
  }

  // sampler._cum of softmax weights (V, D, m), in place (the running sums along V, then each
  // divided by the last), and its rows ``table_rows`` of the (V * D, m) view:
  // SimulatorSampler._tables after the exponentials.
  at::Tensor cum_tables(at::Tensor weights, at::Tensor table_rows) {
    TORCH_CHECK(weights.scalar_type() == at::kFloat && weights.is_contiguous() &&
                    weights.dim() == 3,
                "findrl kernel: cum_tables needs contiguous float32 (values, dists, moves)");
    const int64_t V = weights.size(0), W = weights.size(1) * weights.size(2);
    const int64_t m = weights.size(2);
    float* w = weights.data_ptr<float>();
    for (int64_t i = 1; i < V; ++i)
      for (int64_t x = 0; x < W; ++x) w[i * W + x] += w[(i - 1) * W + x];
    std::vector<float> last(w + (V - 1) * W, w + V * W);
    for (int64_t i = 0; i < V; ++i)
      for (int64_t x = 0; x < W; ++x) w[i * W + x] /= last[x];
    at::Tensor rows = table_rows.to(at::kLong).contiguous();
    const int64_t* RW = rows.data_ptr<int64_t>();
    const int64_t n_rows = rows.numel(), n_all = V * weights.size(1);
    at::Tensor out = at::empty({n_rows, m}, at::kFloat);
    float* O = out.data_ptr<float>();
    for (int64_t r = 0; r < n_rows; ++r) {
      TORCH_CHECK(RW[r] >= 0 && RW[r] < n_all, "findrl kernel: cum_tables: row out of range");
      std::memcpy(O + r * m, w + RW[r] * m, m * sizeof(float));
    }
    return out;
  }

  // The facts (n, 14) of move keys: the mixed-radix digits of each key.
  at::Tensor facts_of(at::Tensor key) {
    at::Tensor k64 = key.to(at::kLong).contiguous();
    const int64_t n = k64.numel();
    at::Tensor facts = at::empty({n, N_FACTS}, at::kLong);
    const int64_t* K_ = k64.data_ptr<int64_t>();
    int64_t* F = facts.data_ptr<int64_t>();
    for (int64_t b = 0; b < n; ++b) {
      F[b * N_FACTS] = K_[b] / radix[0];
      for (int64_t i = 1; i < N_FACTS; ++i)
        F[b * N_FACTS + i] = (K_[b] / radix[i]) % (radix[i - 1] / radix[i]);
    }
    return facts;
  }

  // The draw-table column of each key (DrawCache.find: the kept column, -1 for a key not
  // kept) and the rows of the keys not kept.
  std::vector<at::Tensor> find(at::Tensor key, at::Tensor slots, at::Tensor key_of,
                               at::Tensor keys, at::Tensor entry, at::Tensor recent,
                               at::Tensor recent_entry, int64_t n_kept) {
    const int64_t n = key.numel();
    TORCH_CHECK(key.is_contiguous() && key.dim() == 1, "findrl kernel: key must be 1-d");
    at::Tensor k64 = key.to(at::kLong).contiguous();
    auto sl = slots.contiguous(), ko = key_of.to(at::kLong).contiguous();
    auto ks = keys.to(at::kLong).contiguous(), en = entry.contiguous();
    auto rk = recent.to(at::kLong).contiguous(), re = recent_entry.contiguous();
    const int64_t *K_ = k64.data_ptr<int64_t>(), *SL = sl.data_ptr<int64_t>();
    const int64_t *KO = ko.data_ptr<int64_t>(), *KS = ks.data_ptr<int64_t>();
    const int64_t *EN = en.data_ptr<int64_t>(), *RK = rk.data_ptr<int64_t>();
    const int64_t* RE = re.data_ptr<int64_t>();
    const int64_t n_slots = sl.numel(), n_keys = ks.numel(), n_recent = rk.numel();
    const int64_t n_cols = ko.numel();
    at::Tensor out = at::empty({n}, at::kLong);
    int64_t* O = out.data_ptr<int64_t>();
    std::vector<int64_t> miss;
    constexpr int64_t AHEAD = 16;
    for (int64_t b = 0; b < n; ++b) {
      if (n_slots && b + AHEAD < n) __builtin_prefetch(SL + K_[b + AHEAD] % n_slots);
      const int64_t k = K_[b];
      int64_t e = -1;
      if (n_kept && n_slots) {
        const int64_t c = SL[k % n_slots];
        if (c >= 0 && c < n_cols && KO[c] == k) {
          e = c;
        } else {
          const int64_t* p = std::lower_bound(KS, KS + n_keys, k);
          if (p != KS + n_keys && *p == k) {
            e = EN[p - KS];
          } else {
            const int64_t* q = std::lower_bound(RK, RK + n_recent, k);
            if (q != RK + n_recent && *q == k) e = RE[q - RK];
          }
        }
      }
      O[b] = e;
      if (e < 0) miss.push_back(b);
    }
    at::Tensor rows = at::empty({static_cast<int64_t>(miss.size())}, at::kLong);
    if (!miss.empty())
      std::memcpy(rows.data_ptr<int64_t>(), miss.data(), miss.size() * sizeof(int64_t));
    return {out, rows};
  }

  // A step's end, in one call: draw (ELD's answer), ground (its move in the world, the
  // turn's end) and observe. Returns ground's five and observe's four.
  std::vector<at::Tensor> answer(at::Tensor table_t, at::Tensor idx, at::Tensor state,
                                 at::Tensor hel_act, at::Generator gen, bool mishear,
                                 double p_ot, double p_l, bool perceive) {
    const int64_t n = idx.numel();
    buf_a.resize(n), buf_da.resize(n), buf_b.resize(N_BELIEFS * n);
    draw_into(table_t, idx, gen, buf_a.data(), buf_da.data(), buf_b.data());
    TORCH_CHECK(hel_act.scalar_type() == at::kLong && hel_act.is_contiguous() &&
                    hel_act.numel() == n,
                "findrl kernel: hel_act must be contiguous int64");
    auto out = ground_raw(state, buf_a.data(), buf_da.data(), buf_b.data(),
                          hel_act.data_ptr<int64_t>(), gen, mishear, p_ot, p_l, perceive);
    c10::optional<at::Tensor> heard;
    if (perceive) heard = out[0];
    auto obs = observe(state, heard);
    out.insert(out.end(), obs.begin(), obs.end());
    return out;
  }

  // ELD's answer from the draw tables (SimulatorSampler._draw_all), the tables move-major
  // (moves, rows): action, DA and beliefs (3, n) into AC, DA, BE.
  void draw_into(const at::Tensor& table_t, const at::Tensor& idx, at::Generator& gen,
                 int64_t* AC, int64_t* DA, int64_t* BE) {
    const int64_t n = idx.numel();
    TORCH_CHECK(idx.scalar_type() == at::kLong && idx.is_contiguous(),
                "findrl kernel: idx must be contiguous int64");
    TORCH_CHECK(table_t.scalar_type() == at::kFloat && table_t.is_contiguous() &&
                    table_t.dim() == 2,
                "findrl kernel: the tables must be contiguous float32 (moves, rows)");
    const int64_t R = table_t.size(1), n_moves = table_t.size(0);
    const float* t = table_t.data_ptr<float>();
    const int64_t* I = idx.data_ptr<int64_t>();
    for (int64_t b = 0; b < n; ++b)
      TORCH_CHECK(I[b] >= 0 && I[b] < n_moves, "findrl kernel: draw-table column out of range");
    if (argmax) {  // rows: action, DA, beliefs (small integers as floats)
      for (int64_t b = 0; b < n; ++b) {
        const float* c = t + I[b] * R;
        AC[b] = static_cast<int64_t>(c[0]);
        DA[b] = static_cast<int64_t>(c[1]);
        for (int64_t h = 0; h < N_BELIEFS; ++h) BE[h * n + b] = static_cast<int64_t>(c[2 + h]);
      }
      return;
    }
    at::Tensor u = at::rand({N_BELIEFS + 2, n}, gen);
    const float* U = u.data_ptr<float>();
    const int64_t nb = N_BELIEFS * (belief_size - 1);
    constexpr int64_t AHEAD = 16;  // rows whose tables are fetched ahead (a move is random)
    for (int64_t b = 0; b < std::min(n, AHEAD); ++b) prefetch_row(t + I[b] * R, R);
    for (int64_t b = 0; b < n; ++b) {
      if (b + AHEAD < n) prefetch_row(t + I[b + AHEAD] * R, R);
      const float* c = t + I[b] * R;
      for (int64_t h = 0; h < N_BELIEFS; ++h) {
        int64_t cnt = 0;
        const float v = U[h * n + b];
        for (int64_t j = 0; j < belief_size - 1; ++j) cnt += c[j * N_BELIEFS + h] <= v;
        BE[h * n + b] = cnt;
      }
      int64_t a = 0;
      const float va = U[N_BELIEFS * n + b];
      for (int64_t j = 0; j < n_act - 1; ++j) a += c[nb + j] <= va;
      int64_t jd = 0;
      const float vd = U[(N_BELIEFS + 1) * n + b];
      for (int64_t j = 0; j < k_da - 1; ++j) jd += c[nb + n_act - 1 + j * n_act + a] <= vd;
      AC[b] = a;
      DA[b] = eld_da_list[a * k_da + jd];
    }
  }

  // ELD's move grounded in the world (WorldDynamics._ground_eld, with _mishear, the hearing
  // of HeardMoves and _misperceive), in place on ``state``. ``hel_act`` undefined: an opening.
  // Returns ELD's move as HEL perceived it (n, 2) int16 (undefined without perception), and
  // for a step (``hel_act`` given) its reward (n, 1), terminated, truncated and done (n, 1).
  std::vector<at::Tensor> ground(at::Tensor state, at::Tensor action, at::Tensor da,
                                 at::Tensor beliefs, c10::optional<at::Tensor> hel_act,
                                 at::Generator gen, bool mishear, double p_ot_d, double p_l_d,
                                 bool perceive) {
    check_state(state);
    const int64_t n = state.size(0);
    TORCH_CHECK(action.scalar_type() == at::kLong && da.scalar_type() == at::kLong &&
                    beliefs.scalar_type() == at::kLong && action.is_contiguous() &&
                    da.is_contiguous() && beliefs.is_contiguous() && action.numel() == n &&
                    da.numel() == n && beliefs.numel() == N_BELIEFS * n,
                "findrl kernel: ELD's move must be contiguous int64");
    const int64_t* H = nullptr;
    if (hel_act.has_value()) {
      TORCH_CHECK(hel_act->scalar_type() == at::kLong && hel_act->is_contiguous() &&
                      hel_act->numel() == n,
                  "findrl kernel: hel_act must be contiguous int64");
      H = hel_act->data_ptr<int64_t>();
    }
    return ground_raw(state, action.data_ptr<int64_t>(), da.data_ptr<int64_t>(),
                      beliefs.data_ptr<int64_t>(), H, gen, mishear, p_ot_d, p_l_d, perceive);
  }

  std::vector<at::Tensor> ground_raw(at::Tensor& state, const int64_t* AC, const int64_t* DA,
                                     const int64_t* BE, const int64_t* H, at::Generator& gen,
                                     bool mishear, double p_ot_d, double p_l_d, bool perceive) {
    check_state(state);
    const int64_t n = state.size(0);
    TORCH_CHECK(!perceive || h_width >= 0, "findrl kernel: perception without hearing tables");
    const bool step = H != nullptr;
    int16_t* S = state.data_ptr<int16_t>();
    const float p_ot = static_cast<float>(p_ot_d), p_l = static_cast<float>(p_l_d);
    // the rows that draw: a guessed location, a mishearing
    int64_t n_guess = 0, n_mish = 0;
    for (int64_t b = 0; b < n; ++b) {
      const int16_t* s = S + b * K;
      const int64_t a = AC[b];
      TORCH_CHECK(a >= 0 && a < n_act, "ELD action ", a, " out of range");
      const bool go = gives_ot[a], gl = gives_l[a];
      const int64_t intended = s[INTENDED];
      const bool stale = intended < 0 || s[elim_at + std::max<int64_t>(intended, 0)] != 0;
      n_guess += gl && stale;
      n_mish += mishear && ((go && s[OT_GIVEN] == 0) || (gl && s[L_GIVEN] == 0));
    }
    at::Tensor u5, ug, um;
    if (perceive) u5 = at::rand({n, 5}, gen);
    if (n_guess) ug = at::rand({n_guess, n_loc}, gen);
    if (n_mish) um = at::rand({n_mish, 4}, gen);
    const float* U5 = perceive ? u5.data_ptr<float>() : nullptr;
    const float* UG = n_guess ? ug.data_ptr<float>() : nullptr;
    const float* UM = n_mish ? um.data_ptr<float>() : nullptr;
    at::Tensor heard_out, reward, terminated, truncated, done;
    int16_t* HO = nullptr;
    if (perceive) {
      heard_out = at::empty({n, 2}, at::kShort);
      HO = heard_out.data_ptr<int16_t>();
    }
    float* RW = nullptr;
    bool *TE = nullptr, *TR = nullptr, *DO = nullptr;
    if (step) {
      reward = at::empty({n, 1}, at::kFloat);
      terminated = at::empty({n, 1}, at::kBool);
      truncated = at::empty({n, 1}, at::kBool);
      done = at::empty({n, 1}, at::kBool);
      RW = reward.data_ptr<float>(), TE = terminated.data_ptr<bool>();
      TR = truncated.data_ptr<bool>(), DO = done.data_ptr<bool>();
    }
    std::vector<int64_t> pref(n_loc);
    int64_t gi = 0, mi = 0;
    for (int64_t b = 0; b < n; ++b) {
      int16_t* s = S + b * K;
      const int64_t a = AC[b];
      const bool go = gives_ot[a], gl = gives_l[a], gives = go || gl;
      // the robot's perception (HeardMoves)
      int64_t heard_a = 0, heard_da = 0, out_ot = 0, out_l = 0;
      if (perceive) {
        const float* u = U5 + b * 5;
        const int64_t said = DA[b] + a * h_n_da;
        TORCH_CHECK(said >= 0 && said < h_rows, "findrl kernel: ELD move out of the profile");
        int64_t col = 0;
        for (int64_t j = 0; j < h_width; ++j) col += h_cdf[said * h_width + j] <= u[0];
        const int64_t heard = h_heard[col];
        int64_t out[2];
        for (int64_t sl = 0; sl < 2; ++sl) {
          const float v = u[1 + sl];
          int64_t o = v < h_sub[said * 2 + sl] ? 1 : (v < h_lost[said * 2 + sl] ? 2 : 0);
          out[sl] = h_carries[heard * 2 + sl] ? o : 2;
        }
        heard_a = heard / h_n_da, heard_da = heard % h_n_da, out_ot = out[0], out_l = out[1];
      }
      const bool shown_target = step && H[b] == H_VERIFY_O && s[HEL_SHOWN] == s[TARGET];
      // the location ELD names: the one in mind, else a guess among the unsearched
      int64_t intended = s[INTENDED];
      const bool stale = intended < 0 || s[elim_at + std::max<int64_t>(intended, 0)] != 0;
      if (gl && stale) {
        for (int64_t l = 0; l < n_loc; ++l) {
          const bool open = s[elim_at + l] == 0;
          pref[l] = open * 2 + (open && s[seen_at + l] == 0);
        }
        intended = argmax_sum(pref.data(), UG + gi * n_loc, n_loc);
        ++gi;
      }
      int64_t hel_ot = go ? s[TARGET] : s[HEL_OT];
      int64_t hel_loc = gl ? intended : s[HEL_LOC];
      const int64_t given_ot = s[OT_GIVEN], given_l = s[L_GIVEN];
      int64_t rev_ot = s[REV_OT] & !go, rev_l = s[REV_L] & !gl, rev_o = s[REV_O] & !gives;
      if (step) {
        const int64_t ha = H[b];
        const bool is_vl = ha == H_VERIFY_L, is_vo = ha == H_VERIFY_O;
        bool neg = a == E_NEGATE;
        const int64_t last_loc = s[LAST_LOC];
        const bool not_there =
            neg && (is_vl || is_vo) && last_loc >= 0 && last_loc != s[TARGET_LOC];
        if (not_there) {
          s[elim_at + std::max<int64_t>(last_loc, 0)] = 1;
          if (intended == last_loc) intended = -1;
        }
        if (perceive) neg = heard_a == E_NEGATE;
        rev_l = rev_l | (neg && is_vl);
        const bool wrong_ot = hel_ot != s[TARGET];
        rev_ot = rev_ot | (neg && (ha == H_VERIFY_OT || (is_vo && wrong_ot)));
        rev_o = rev_o | (neg && is_vo);
      }
      const bool heard_ot = go && given_ot == 0, heard_l = gl && given_l == 0;
      if (mishear && (heard_ot || heard_l)) {  // _mishear
        const float* u = UM + mi * 4;
        ++mi;
        const bool flip_ot = heard_ot && u[0] < p_ot && n_obj > 1;
        const bool flip_l = heard_l && u[1] < p_l && n_loc > 1;
        const int64_t w_ot =
            (s[TARGET] + 1 + static_cast<int64_t>(u[2] * static_cast<float>(n_obj - 1))) % n_obj;
        const int64_t w_l =
            (intended + 1 + static_cast<int64_t>(u[3] * static_cast<float>(n_loc - 1))) % n_loc;
        if (flip_ot) hel_ot = w_ot;
        if (flip_l) hel_loc = w_l;
      }
      if (perceive) {  // _misperceive
        const float* u = U5 + b * 5;
        const int64_t w_ot =
            (s[TARGET] + 1 + static_cast<int64_t>(u[3] * static_cast<float>(n_obj - 1))) % n_obj;
        const int64_t v_ot = (n_obj > 1 && out_ot == 1) ? w_ot : hel_ot;
        const int64_t w_l =
            (intended + 1 + static_cast<int64_t>(u[4] * static_cast<float>(n_loc - 1))) % n_loc;
        const int64_t v_l = (n_loc > 1 && out_l == 1) ? w_l : hel_loc;
        hel_ot = (go && out_ot == 2) ? s[HEL_OT] : (go ? v_ot : hel_ot);
        hel_loc = (gl && out_l == 2) ? s[HEL_LOC] : (gl ? v_l : hel_loc);
        HO[b * 2] = static_cast<int16_t>(heard_a);
        HO[b * 2 + 1] = static_cast<int16_t>(heard_da);
      }
      const int64_t hel_shown = gives ? -1 : s[HEL_SHOWN];
      s[INTENDED] = intended, s[HEL_OT] = hel_ot, s[HEL_LOC] = hel_loc;
      s[HEL_SHOWN] = hel_shown;
      s[OT_GIVEN] = given_ot | go, s[L_GIVEN] = given_l | gl;
      for (int64_t h = 0; h < N_BELIEFS; ++h) s[B_OT + h] = BE[h * n + b];
      s[ELD_ACTION] = a, s[ELD_DA] = DA[b];
      s[REV_OT] = rev_ot, s[REV_L] = rev_l, s[REV_O] = rev_o;
      s[OT_HEARD] = heard_ot, s[L_HEARD] = heard_l;
      if (step) {  // FindEnv._step's end: the turn, success, truncation, reward
        const bool success = shown_target && a == E_AFFIRM;
        const int16_t turn = static_cast<int16_t>(s[TURN] + 1);
        s[TURN] = turn;
        const bool trunc = turn >= max_turns && !success;
        RW[b] = success ? r_success : (trunc ? r_failure : r_step);
        TE[b] = success, TR[b] = trunc, DO[b] = success || trunc;
      }
    }
    return {heard_out, reward, terminated, truncated, done};
  }

  // New episodes after ELD's opening drawn from the corpus' (WorldDynamics._new_episodes):
  // the world, torch.multinomial of the openings' weights, ground. Returns the state and
  // ELD's move as HEL perceived it (undefined without perception).
  std::vector<at::Tensor> open_episodes(int64_t n, at::Tensor open_w, at::Tensor open_keys,
                                        at::Generator gen, bool mishear, double p_ot,
                                        double p_l, bool perceive) {
    at::Tensor state = new_episodes(n, gen);
    at::Tensor pick = n ? at::multinomial(open_w, n, true, gen) : at::zeros({0}, at::kLong);
    at::Tensor keys = open_keys.to(at::kLong).contiguous();
    TORCH_CHECK(keys.dim() == 2 && keys.size(1) == 2 + N_BELIEFS,
                "findrl kernel: openings must be (action, DA, 3 beliefs)");
    const int64_t* KY = keys.data_ptr<int64_t>();
    const int64_t* PK = pick.data_ptr<int64_t>();
    buf_a.resize(n), buf_da.resize(n), buf_b.resize(N_BELIEFS * n);
    for (int64_t b = 0; b < n; ++b) {
      const int64_t* k = KY + PK[b] * (2 + N_BELIEFS);
      buf_a[b] = k[0], buf_da[b] = k[1];
      for (int64_t h = 0; h < N_BELIEFS; ++h) buf_b[h * n + b] = k[2 + h];
    }
    auto out = ground_raw(state, buf_a.data(), buf_da.data(), buf_b.data(), nullptr, gen,
                          mishear, p_ot, p_l, perceive);
    return {state, out[0]};
  }

  // New episodes before ELD's opening (the start of WorldDynamics._new_episodes).
  at::Tensor new_episodes(int64_t n, at::Generator gen) {
    at::Tensor state = at::zeros({n, K}, at::kShort);
    at::Tensor u = at::rand({n * (n_obj + 2)}, gen);  // placement, target, ELD knows
    const float* U = u.data_ptr<float>();
    int16_t* S = state.data_ptr<int16_t>();
    for (int64_t b = 0; b < n; ++b) {
      int16_t* s = S + b * K;
      for (int64_t o = 0; o < n_obj; ++o)
        s[pl_at + o] = static_cast<int16_t>(U[b * n_obj + o] * static_cast<float>(n_loc));
      const int64_t target =
          static_cast<int64_t>(U[n * n_obj + b] * static_cast<float>(n_obj));
      const int64_t target_loc = s[pl_at + target];
      const bool knows = U[n * n_obj + n + b] < knows_prob;
      s[TARGET] = target, s[TARGET_LOC] = target_loc, s[ELD_KNOWS] = knows;
      s[INTENDED] = knows ? target_loc : -1;
      s[HEL_OT] = -1, s[HEL_LOC] = -1, s[HEL_SHOWN] = -1, s[LAST_LOC] = -1;
    }
    return state;
  }

  // A new tensor: ``old`` with ``part`` in ``rows`` (merge.copy_rows_ of a clone, in one
  // pass: the bytes of old, then those of part's rows).
  at::Tensor merge_rows(at::Tensor old, at::Tensor rows, at::Tensor part) {
    TORCH_CHECK(old.dim() >= 1 && part.dim() == old.dim() && old.scalar_type() == part.scalar_type(),
                "findrl kernel: merge_rows needs tensors of one dtype and rank");
    for (int64_t d = 1; d < old.dim(); ++d)
      TORCH_CHECK(old.size(d) == part.size(d), "findrl kernel: merge_rows: row shapes differ");
    TORCH_CHECK(rows.scalar_type() == at::kLong && rows.dim() == 1 &&
                    rows.numel() == part.size(0),
                "findrl kernel: merge_rows: one int64 row index per row of part");
    at::Tensor src = old.contiguous(), p = part.contiguous(), r = rows.contiguous();
    at::Tensor out = at::empty(old.sizes(), old.options().memory_format(at::MemoryFormat::Contiguous));
    const int64_t n = old.size(0), row_bytes = old.numel() ? old.nbytes() / n : 0;
    if (old.nbytes()) std::memcpy(out.data_ptr(), src.data_ptr(), old.nbytes());
    char* O = static_cast<char*>(out.data_ptr());
    const char* P = static_cast<const char*>(p.data_ptr());
    const int64_t* R = r.data_ptr<int64_t>();
    for (int64_t i = 0; i < r.numel(); ++i) {
      TORCH_CHECK(R[i] >= 0 && R[i] < n, "findrl kernel: merge_rows: row ", R[i], " out of range");
      std::memcpy(O + R[i] * row_bytes, P + i * row_bytes, row_bytes);
    }
    return out;
  }

  // A new (n, ...) tensor with ``part`` in ``rows`` and the other rows unset (FindEnv._reset's
  // copy_rows_ into new_empty).
  at::Tensor spread_rows(int64_t n, at::Tensor rows, at::Tensor part) {
    TORCH_CHECK(part.dim() >= 1 && rows.scalar_type() == at::kLong && rows.dim() == 1 &&
                    rows.numel() == part.size(0),
                "findrl kernel: spread_rows: one int64 row index per row of part");
    std::vector<int64_t> shape(part.sizes().begin(), part.sizes().end());
    shape[0] = n;
    at::Tensor out = at::empty(shape, part.options().memory_format(at::MemoryFormat::Contiguous));
    at::Tensor p = part.contiguous(), r = rows.contiguous();
    const int64_t m = p.size(0), row_bytes = m ? p.nbytes() / m : 0;
    char* O = static_cast<char*>(out.data_ptr());
    const char* P = static_cast<const char*>(p.data_ptr());
    const int64_t* R = r.data_ptr<int64_t>();
    for (int64_t i = 0; i < m; ++i) {
      TORCH_CHECK(R[i] >= 0 && R[i] < n, "findrl kernel: spread_rows: row ", R[i], " out of range");
      std::memcpy(O + R[i] * row_bytes, P + i * row_bytes, row_bytes);
    }
    return out;
  }

  // WorldDynamics.observe: observation, hel_state, eld_move, action_mask.
  std::vector<at::Tensor> observe(at::Tensor state, c10::optional<at::Tensor> heard) {
    check_state(state);
    const int64_t n = state.size(0);
    const int16_t* S = state.data_ptr<int16_t>();
    const int16_t* HE = nullptr;
    if (heard.has_value()) {
      TORCH_CHECK(heard->scalar_type() == at::kShort && heard->is_contiguous() &&
                      heard->numel() == 2 * n,
                  "findrl kernel: heard must be contiguous int16 (n, 2)");
      HE = heard->data_ptr<int16_t>();
    }
    at::Tensor obs = at::empty({n, obs_dim}, at::kFloat);
    at::Tensor hel_state = at::empty({n, 3}, at::kLong);
    at::Tensor eld_move = at::empty({n, 2}, at::kLong);
    at::Tensor mask = at::empty({n, n_pairs}, at::kBool);
    float* O = obs.data_ptr<float>();
    int64_t *HS = hel_state.data_ptr<int64_t>(), *EM = eld_move.data_ptr<int64_t>();
    bool* M = mask.data_ptr<bool>();
    const float* OT = obs_table.data_ptr<float>();
    const bool* MT = mask_table.data_ptr<bool>();
    const int64_t n_rows = obs_table.size(0);
    for (int64_t b = 0; b < n; ++b) {
      const int16_t* s = S + b * K;
      const int64_t target = s[TARGET], hl = s[HEL_LOC];
      const int64_t known = hl >= 0;
      const bool bad_l = hl != s[INTENDED] || s[elim_at + std::max<int64_t>(hl, 0)] != 0;
      int64_t x[3] = {match(s[HEL_OT], target), known + (known && bad_l),
                      match(s[HEL_SHOWN], target)};
      if (realistic)
        for (int64_t i = 0; i < 3; ++i) x[i] -= (x[i] == 2 && s[REV_OT + i] == 0);
      const int64_t e0 = HE ? HE[b * 2] : s[ELD_ACTION];
      const int64_t e1 = HE ? HE[b * 2 + 1] : s[ELD_DA];
      const int64_t key = (x[2] + 3 * x[1] + 9 * x[0]) * (n_act * n_da) + e0 * n_da + e1;
      TORCH_CHECK(key >= 0 && key < n_rows, "findrl kernel: observation key out of range");
      std::memcpy(O + b * obs_dim, OT + key * obs_dim, obs_dim * sizeof(float));
      HS[b * 3] = x[0], HS[b * 3 + 1] = x[1], HS[b * 3 + 2] = x[2];
      EM[b * 2] = e0, EM[b * 2 + 1] = e1;
      const int64_t given = s[L_GIVEN] + 2 * s[OT_GIVEN];
      std::memcpy(M + b * n_pairs, MT + given * n_pairs, n_pairs * sizeof(bool));
    }
    return {obs, hel_state, eld_move, mask};
  }

 private:
  int64_t n_obj, n_loc, K, n_da, n_act, obs_dim, n_pairs, max_turns, belief_size, k_da;
  bool argmax, realistic;
  int64_t pl_at, seen_at, elim_at, shown_at;
  std::vector<int64_t> pair_action, pair_uses_loc, closed, gives_ot, gives_l, radix;
  std::vector<int64_t> eld_da_list, score_fresh, score_shown;
  at::Tensor obs_table, mask_table;
  float knows_prob, r_success, r_failure, r_step;
  int64_t h_width = -1, h_rows = 0, h_n_da = 1;
  std::vector<float> h_cdf, h_sub, h_lost;
  std::vector<int64_t> h_heard, h_carries;
  std::vector<int64_t> buf_a, buf_da, buf_b;  // answer's draws, kept across calls
  std::vector<int64_t> pair_da, pointing_of, ho_of, code_order;
  int64_t P_LOCATION = 0, M_NONE = 0, HO_TOUCH = 0, OT_NONE = 0, OT_TARGET = 0, OT_OTHER = 0;
  int64_t SEEN_NONE = 0, SEEN_YES = 0, SEEN_NO = 0;
  std::vector<int64_t> dists;
  int64_t d_values = 0, d_dists = 0, d_out = 0;
};

}  // namespace

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  pybind11::class_<Kernel>(m, "Kernel")
      .def(pybind11::init<std::vector<int64_t>, std::vector<at::Tensor>, std::vector<double>>())
      .def("set_hearing", &Kernel::set_hearing)
      .def("hel_move", &Kernel::hel_move)
      .def("find", &Kernel::find)
      .def("facts_of", &Kernel::facts_of)
      .def("answer", &Kernel::answer)
      .def("ground", &Kernel::ground)
      .def("new_episodes", &Kernel::new_episodes)
      .def("open_episodes", &Kernel::open_episodes)
      .def("move_codes", &Kernel::move_codes)
      .def("cum_tables", &Kernel::cum_tables)
      .def("set_dists", &Kernel::set_dists)
      .def("shifted_logits", &Kernel::shifted_logits)
      .def("set_codes", &Kernel::set_codes)
      .def("observe", &Kernel::observe)
      .def("merge_rows", &Kernel::merge_rows)
      .def("spread_rows", &Kernel::spread_rows);
}
