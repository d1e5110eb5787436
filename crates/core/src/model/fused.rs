//! The fused f32 LSTM forward pass (gates summed per register-held block of
//! lanes, branch-free rational tanh/sigmoid, AVX-512 or AVX2 builds of the
//! same code where the CPU has them): the hot path.

/// LSTM + linear head weights as flat f32 arrays, PyTorch layout and gate order (i, f, g, o).
#[derive(Debug, Clone, PartialEq)]
pub struct LstmWeights {
    /// Input features per step.
    pub input: usize,
    /// Hidden size.
    pub hidden: usize,
    /// Outputs.
    pub output: usize,
    /// `weight_ih_l0`, [4H, I] row-major.
    pub w_ih: Vec<f32>,
    /// `weight_hh_l0`, [4H, H] row-major.
    pub w_hh: Vec<f32>,
    /// `bias_ih_l0`, [4H].
    pub b_ih: Vec<f32>,
    /// `bias_hh_l0`, [4H].
    pub b_hh: Vec<f32>,
    /// `head.weight`, [O, H].
    pub head_w: Vec<f32>,
    /// `head.bias`, [O].
    pub head_b: Vec<f32>,
    /// `skip.weight`, [O, S·I] row-major (optional, empty = none): a linear path
    /// from the whole normalized input sequence (S steps of I features) to the
    /// outputs, added to the head. It holds the ridge blend `train` fits.
    pub skip_w: Vec<f32>,
}

/// Name of the optional linear skip tensor ([`LstmWeights::skip_w`]).
pub(crate) const SKIP_TENSOR: &str = "skip.weight";

/// Tensor names in the file.
pub const TENSOR_NAMES: [&str; 6] =
    ["lstm.weight_ih_l0", "lstm.weight_hh_l0", "lstm.bias_ih_l0", "lstm.bias_hh_l0", "head.weight", "head.bias"];

/// Gate lanes summed together, their accumulators held in registers over
/// the whole input and hidden sum (eight AVX2 vectors of eight f32). The 4H
/// gates are padded with zero weights to a multiple of this; the AVX-512
/// build sums [`WIDE_GATE_BLOCK`] lanes at a time where it can. Each lane's sum
/// keeps the order bias, input, hidden whatever the block, so every build
/// gives the same bits.
pub(crate) const GATE_BLOCK: usize = 64;

/// Lanes per block in the AVX-512 build (sixteen vectors of sixteen f32: the
/// add latency is hidden behind that many independent sums).
pub(crate) const WIDE_GATE_BLOCK: usize = 256;

/// Environment variable naming the [`Isa`] build to run ([`Isa::best`]).
pub(crate) const ISA_ENV: &str = "DVL_GAPFILL_ISA";

/// Instruction sets the fused pass is built for. Every build does the same
/// f32 operations in the same order (no fused multiply-add), so all give the
/// same bits; they differ in lanes per instruction only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// Baseline build (SSE2 on x86-64), any CPU.
    Portable,
    /// AVX2 build, eight f32 lanes.
    Avx2,
    /// AVX-512F build, sixteen f32 lanes and [`WIDE_GATE_BLOCK`] blocks.
    Avx512,
}

impl Isa {
    /// Every build, narrowest first.
    pub const ALL: [Isa; 3] = [Isa::Portable, Isa::Avx2, Isa::Avx512];

    /// The build [`FusedLstm::forward`] uses: the widest this CPU runs, or the
    /// one named by the environment variable [`ISA_ENV`] (`portable`, `avx2`,
    /// `avx512`) when the CPU runs that one; any other value is ignored. All
    /// builds give the same bits, so the variable changes only the speed (to
    /// measure a narrower CPU's cost on a wider one). Read once per process.
    pub fn best() -> Isa {
        static CHOSEN: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *CHOSEN.get_or_init(|| {
            let named = std::env::var(ISA_ENV).ok().and_then(|v| Isa::from_name(v.trim()));
            named.filter(|isa| isa.available()).unwrap_or_else(Isa::widest)
        })
    }

    /// The widest build this CPU runs.
    pub(crate) fn widest() -> Isa {
        Isa::ALL.into_iter().rev().find(|isa| isa.available()).unwrap_or(Isa::Portable)
    }

    /// The build with this [`Isa::name`], if any.
    pub(crate) fn from_name(name: &str) -> Option<Isa> {
        Isa::ALL.into_iter().find(|isa| isa.name() == name)
    }

    /// True when this CPU runs the build.
    pub fn available(self) -> bool {
        match self {
            Isa::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx2 | Isa::Avx512 => false,
        }
    }

    /// True when two passes of one model in one weight sweep
    /// ([`FusedLstm::forward_pair`]) cost clearly less than two passes, so the
    /// engine pairs them: the portable and AVX2 builds (a pair clearly faster
    /// than two passes, the full ping cheaper), not the AVX-512 one (where the
    /// extra input building of a pair outweighs the saving: its full ping
    /// dearer). Measured in `docs/performance.md`; docs/journal.md, 2026-12-25.
    pub(crate) fn pairs_pay_off(self) -> bool {
        self != Isa::Avx512
    }

    /// Lower-case name (benchmark ids, logs).
    pub fn name(self) -> &'static str {
        match self {
            Isa::Portable => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }
}

/// Precomputed layout for the fused forward pass.
#[derive(Debug, Clone)]
pub struct FusedLstm {
    input: usize,
    hidden: usize,
    output: usize,
    /// W_ih transposed, [I][G] with G = 4H padded to whole [`GATE_BLOCK`]s.
    w_ih_t: Vec<f32>,
    /// W_hh transposed, [H][G], zero padded like `w_ih_t`.
    w_hh_t: Vec<f32>,
    /// b_ih + b_hh, zero padded to G.
    bias: Vec<f32>,
    head_w: Vec<f32>,
    head_b: Vec<f32>,
    skip_w: Vec<f32>,
    /// False when every head weight is 0: the output is then the head bias
    /// plus the skip path whatever the hidden state (an *exact* one-missing
    /// model, or a blend with ridge weight 1), and the recurrence is not run.
    head_reads_lstm: bool,
}

/// Scratch buffers so the hot path does not allocate.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    gates: Vec<f32>,
    h: Vec<f32>,
    c: Vec<f32>,
}

/// tanh as a branch-free rational approximation (Eigen's `generic_fast_tanh_float`,
/// within a few ulp of `f32::tanh`; pinned by a unit test), so the gate loops vectorize.
#[inline(always)]
#[allow(clippy::excessive_precision)] // the published coefficients, as written
pub(crate) fn fast_tanh(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    const A1: f32 = 4.893_524_6e-3;
    const A3: f32 = 6.372_619_3e-4;
    const A5: f32 = 1.485_722_4e-5;
    const A7: f32 = 5.122_297e-8;
    const A9: f32 = -8.604_671_5e-11;
    const A11: f32 = 2.000_187_9e-13;
    const A13: f32 = -2.760_768_5e-16;
    const B0: f32 = 4.893_525_2e-3;
    const B2: f32 = 2.268_434_6e-3;
    const B4: f32 = 1.185_347_1e-4;
    const B6: f32 = 1.198_258_4e-6;
    let xc = x.clamp(-CLAMP, CLAMP);
    let x2 = xc * xc;
    let p = ((((((A13 * x2 + A11) * x2 + A9) * x2 + A7) * x2 + A5) * x2 + A3) * x2 + A1) * xc;
    let q = ((B6 * x2 + B4) * x2 + B2) * x2 + B0;
    let r = p / q;
    if x.abs() < 4e-4 {
        x
    } else {
        r
    }
}

/// The logistic function through [`fast_tanh`]: σ(x) = ½·tanh(x/2) + ½.
#[inline(always)]
pub(crate) fn fast_sigmoid(x: f32) -> f32 {
    0.5 * fast_tanh(0.5 * x) + 0.5
}

impl LstmWeights {
    /// Shapes expected for each tensor, in [`TENSOR_NAMES`] order.
    pub fn shapes(input: usize, hidden: usize, output: usize) -> [Vec<usize>; 6] {
        [vec![4 * hidden, input], vec![4 * hidden, hidden], vec![4 * hidden], vec![4 * hidden], vec![output, hidden], vec![output]]
    }

    /// Tensors in [`TENSOR_NAMES`] order.
    pub fn tensors(&self) -> [&[f32]; 6] {
        [&self.w_ih, &self.w_hh, &self.b_ih, &self.b_hh, &self.head_w, &self.head_b]
    }

    /// Inputs per output of the linear skip path (sequence length × features);
    /// 0 when there is none.
    pub(crate) fn skip_inputs(&self) -> usize {
        self.skip_w.len() / self.output.max(1)
    }

    /// The fused, transposed and padded layout for [`FusedLstm::forward`].
    pub fn fused(&self) -> FusedLstm {
        let gates = 4 * self.hidden;
        let padded = gates.div_ceil(GATE_BLOCK) * GATE_BLOCK;
        let mut bias = vec![0.0; padded];
        for (r, b) in bias.iter_mut().enumerate().take(gates) {
            *b = self.b_ih[r] + self.b_hh[r];
        }
        FusedLstm {
            input: self.input,
            hidden: self.hidden,
            output: self.output,
            w_ih_t: transpose_padded(&self.w_ih, (gates, self.input), padded),
            w_hh_t: transpose_padded(&self.w_hh, (gates, self.hidden), padded),
            bias,
            head_w: self.head_w.clone(),
            head_b: self.head_b.clone(),
            skip_w: self.skip_w.clone(),
            head_reads_lstm: self.head_w.iter().any(|w| *w != 0.0),
        }
    }
}

/// A row-major [gates, cols] matrix transposed to [cols][padded], rows past
/// `gates` zero.
fn transpose_padded(w: &[f32], (gates, cols): (usize, usize), padded: usize) -> Vec<f32> {
    let mut t = vec![0.0; cols * padded];
    for r in 0..gates {
        for c in 0..cols {
            t[c * padded + r] = w[r * cols + c];
        }
    }
    t
}

/// Lanes `offset..offset + B` of the gate pre-activations, `bias + W_ih·x
/// (+ W_hh·h)` summed in that order per lane with the block held in registers
/// (`w_ih_t`: [I][G], `w_hh_t`: [H][G]; `h` is `None` at the first step, where
/// it is zero).
#[inline(always)]
fn gate_block<const B: usize>(
    offset: usize,
    bias: &[f32],
    (w_ih_t, x): (&[f32], &[f32]),
    (w_hh_t, h): (&[f32], Option<&[f32]>),
    out: &mut [f32],
) {
    let g_n = bias.len();
    let mut acc = [0.0f32; B];
    acc.copy_from_slice(&bias[offset..offset + B]);
    for (c, &xc) in x.iter().enumerate() {
        let row = &w_ih_t[c * g_n + offset..c * g_n + offset + B];
        for (a, w) in acc.iter_mut().zip(row) {
            *a += w * xc;
        }
    }
    if let Some(h) = h {
        for (c, &hc) in h.iter().enumerate() {
            let row = &w_hh_t[c * g_n + offset..c * g_n + offset + B];
            for (a, w) in acc.iter_mut().zip(row) {
                *a += w * hc;
            }
        }
    }
    out[offset..offset + B].copy_from_slice(&acc);
}

/// [`gate_block`] for two sequences through the same weights: each weight
/// row is loaded once for both sums (each lane of each sum in the same order
/// as alone, so the same bits).
#[inline(always)]
fn gate_block_pair<const B: usize>(
    offset: usize,
    bias: &[f32],
    (w_ih_t, x): (&[f32], [&[f32]; 2]),
    (w_hh_t, h): (&[f32], Option<[&[f32]; 2]>),
    out: [&mut [f32]; 2],
) {
    let g_n = bias.len();
    let (mut acc0, mut acc1) = ([0.0f32; B], [0.0f32; B]);
    acc0.copy_from_slice(&bias[offset..offset + B]);
    acc1.copy_from_slice(&bias[offset..offset + B]);
    for c in 0..x[0].len() {
        let row = &w_ih_t[c * g_n + offset..c * g_n + offset + B];
        let (x0, x1) = (x[0][c], x[1][c]);
        for ((a0, a1), w) in acc0.iter_mut().zip(acc1.iter_mut()).zip(row) {
            *a0 += w * x0;
            *a1 += w * x1;
        }
    }
    if let Some(h) = h {
        for c in 0..h[0].len() {
            let row = &w_hh_t[c * g_n + offset..c * g_n + offset + B];
            let (h0, h1) = (h[0][c], h[1][c]);
            for ((a0, a1), w) in acc0.iter_mut().zip(acc1.iter_mut()).zip(row) {
                *a0 += w * h0;
                *a1 += w * h1;
            }
        }
    }
    let [o0, o1] = out;
    o0[offset..offset + B].copy_from_slice(&acc0);
    o1[offset..offset + B].copy_from_slice(&acc1);
}

/// One LSTM cell step from the summed gate pre-activations `gates` (i, f, g,
/// o; 4H): activations in place, then `c` and `h` updated.
#[inline(always)]
fn cell_update(gates: &mut [f32], c: &mut [f32], h: &mut [f32]) {
    let h_n = c.len();
    let (ifg, rest) = gates.split_at_mut(2 * h_n);
    let (gg, og) = rest.split_at_mut(h_n);
    // Separate plain slice loops (a chained iterator would not vectorize).
    for x in ifg.iter_mut() {
        *x = fast_sigmoid(*x);
    }
    for x in og.iter_mut() {
        *x = fast_sigmoid(*x);
    }
    for x in gg.iter_mut() {
        *x = fast_tanh(*x);
    }
    let (ig, fg) = ifg.split_at(h_n);
    for ((cell, h), ((&i, &f), (&g, &o))) in c.iter_mut().zip(h.iter_mut()).zip(ig.iter().zip(fg).zip(gg.iter().zip(og.iter()))) {
        *cell = f * *cell + i * g;
        *h = o * fast_tanh(*cell);
    }
}

impl FusedLstm {
    /// Runs the LSTM over `seq` (`steps × input`, row-major, normalized) and the
    /// head on the last hidden state, plus the linear skip path over the whole
    /// `seq` when there is one (the caller checks its length); writes `output`
    /// values into `out`.
    /// Uses the best [`Isa`] the CPU has (same arithmetic, so the same bits,
    /// wider lanes). With an all-zero head the recurrence is skipped: its
    /// hidden state (bounded, so finite for finite input) is multiplied by
    /// zeros only.
    pub fn forward(&self, seq: &[f32], scratch: &mut Scratch, out: &mut [f32]) {
        self.forward_on(Isa::best(), seq, scratch, out);
    }

    /// [`FusedLstm::forward`] built for `isa`; false (nothing written) when
    /// this CPU cannot run it. For benchmarks and the parity tests.
    pub fn forward_on(&self, isa: Isa, seq: &[f32], scratch: &mut Scratch, out: &mut [f32]) -> bool {
        if !isa.available() {
            return false;
        }
        match isa {
            Isa::Portable => self.forward_portable::<GATE_BLOCK>(seq, scratch, out),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU supports AVX-512F (`available` checked it above).
            Isa::Avx512 => unsafe { self.forward_avx512(seq, scratch, out) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU supports AVX2 (`available` checked it above).
            Isa::Avx2 => unsafe { self.forward_avx2(seq, scratch, out) },
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx512 | Isa::Avx2 => return false,
        }
        true
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn forward_avx512(&self, seq: &[f32], scratch: &mut Scratch, out: &mut [f32]) {
        self.forward_portable::<WIDE_GATE_BLOCK>(seq, scratch, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn forward_avx2(&self, seq: &[f32], scratch: &mut Scratch, out: &mut [f32]) {
        self.forward_portable::<GATE_BLOCK>(seq, scratch, out)
    }

    /// The pass, gates summed `WIDE` lanes at a time while whole blocks of
    /// `WIDE` remain, then [`GATE_BLOCK`] at a time.
    #[inline(always)]
    fn forward_portable<const WIDE: usize>(&self, seq: &[f32], scratch: &mut Scratch, out: &mut [f32]) {
        let (i_n, h_n) = (self.input, self.hidden);
        let g_n = 4 * h_n;
        scratch.gates.resize(self.bias.len(), 0.0);
        scratch.h.clear();
        scratch.h.resize(h_n, 0.0);
        scratch.c.clear();
        scratch.c.resize(h_n, 0.0);
        let steps = if self.head_reads_lstm { seq.len() / i_n.max(1) } else { 0 };
        for t in 0..steps {
            let gates = &mut scratch.gates;
            let x = &seq[t * i_n..(t + 1) * i_n];
            let h = (t > 0).then_some(&scratch.h[..]);
            let mut offset = 0;
            while offset + WIDE <= gates.len() {
                gate_block::<WIDE>(offset, &self.bias, (&self.w_ih_t, x), (&self.w_hh_t, h), gates);
                offset += WIDE;
            }
            while offset < gates.len() {
                gate_block::<GATE_BLOCK>(offset, &self.bias, (&self.w_ih_t, x), (&self.w_hh_t, h), gates);
                offset += GATE_BLOCK;
            }
            cell_update(&mut gates[..g_n], &mut scratch.c, &mut scratch.h);
        }
        self.head(seq, &scratch.h, out);
    }

    /// The head on the last hidden state `h`, plus the skip path over `seq`.
    #[inline(always)]
    fn head(&self, seq: &[f32], h: &[f32], out: &mut [f32]) {
        let h_n = self.hidden;
        for (o, slot) in out.iter_mut().enumerate().take(self.output) {
            let row = &self.head_w[o * h_n..(o + 1) * h_n];
            let mut acc = self.head_b[o];
            for (w, h) in row.iter().zip(h) {
                acc += w * h;
            }
            if !self.skip_w.is_empty() {
                let d = self.skip_w.len() / self.output;
                for (w, x) in self.skip_w[o * d..(o + 1) * d].iter().zip(seq) {
                    acc += w * x;
                }
            }
            *slot = acc;
        }
    }

    /// Two passes of the same model in one sweep over the weights: the
    /// outputs of [`FusedLstm::forward`] on each of `seqs` (same length),
    /// bit for bit, for the engine to pair passes of one pattern on one ping.
    pub fn forward_pair(&self, seqs: [&[f32]; 2], scratch: &mut [Scratch; 2], out: [&mut [f32]; 2]) {
        match Isa::best() {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::best` returns only a build the CPU supports.
            Isa::Avx512 => unsafe { self.forward_pair_avx512(seqs, scratch, out) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            Isa::Avx2 => unsafe { self.forward_pair_avx2(seqs, scratch, out) },
            _ => self.forward_pair_portable::<{ GATE_BLOCK / 2 }>(seqs, scratch, out),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn forward_pair_avx512(&self, seqs: [&[f32]; 2], scratch: &mut [Scratch; 2], out: [&mut [f32]; 2]) {
        self.forward_pair_portable::<{ WIDE_GATE_BLOCK / 2 }>(seqs, scratch, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn forward_pair_avx2(&self, seqs: [&[f32]; 2], scratch: &mut [Scratch; 2], out: [&mut [f32]; 2]) {
        self.forward_pair_portable::<{ GATE_BLOCK / 2 }>(seqs, scratch, out)
    }

    /// The paired pass, `WIDE` lanes of both sums at a time, then `GATE_BLOCK / 2`.
    #[inline(always)]
    fn forward_pair_portable<const WIDE: usize>(&self, seqs: [&[f32]; 2], scratch: &mut [Scratch; 2], out: [&mut [f32]; 2]) {
        const NARROW: usize = GATE_BLOCK / 2;
        let (i_n, h_n) = (self.input, self.hidden);
        for s in scratch.iter_mut() {
            s.gates.resize(self.bias.len(), 0.0);
            s.h.clear();
            s.h.resize(h_n, 0.0);
            s.c.clear();
            s.c.resize(h_n, 0.0);
        }
        let steps = if self.head_reads_lstm { seqs[0].len() / i_n.max(1) } else { 0 };
        let [s0, s1] = scratch;
        for t in 0..steps {
            let x = [&seqs[0][t * i_n..(t + 1) * i_n], &seqs[1][t * i_n..(t + 1) * i_n]];
            let h = (t > 0).then_some([&s0.h[..], &s1.h[..]]);
            let mut offset = 0;
            while offset + WIDE <= s0.gates.len() {
                gate_block_pair::<WIDE>(offset, &self.bias, (&self.w_ih_t, x), (&self.w_hh_t, h), [&mut s0.gates, &mut s1.gates]);
                offset += WIDE;
            }
            while offset < s0.gates.len() {
                gate_block_pair::<NARROW>(offset, &self.bias, (&self.w_ih_t, x), (&self.w_hh_t, h), [&mut s0.gates, &mut s1.gates]);
                offset += NARROW;
            }
            cell_update(&mut s0.gates[..4 * h_n], &mut s0.c, &mut s0.h);
            cell_update(&mut s1.gates[..4 * h_n], &mut s1.c, &mut s1.h);
        }
        let [o0, o1] = out;
        self.head(seqs[0], &s0.h, o0);
        self.head(seqs[1], &s1.h, o1);
    }

    /// Number of outputs.
    pub fn output_size(&self) -> usize {
        self.output
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{rngs::StdRng, Rng, SeedableRng};

    /// The LSTM written out plainly (PyTorch layout, one gate at a time), with
    /// each gate summed in the fused pass's order: bias, input, hidden.
    #[allow(clippy::needless_range_loop)] // indexed on purpose: the textbook form
    fn plain_forward(w: &LstmWeights, seq: &[f32]) -> Vec<f32> {
        let (i_n, h_n) = (w.input, w.hidden);
        let (mut h, mut c) = (vec![0.0f32; h_n], vec![0.0f32; h_n]);
        for (t, x) in seq.chunks_exact(i_n).enumerate() {
            let gate = |r: usize| {
                let mut a = w.b_ih[r] + w.b_hh[r];
                for k in 0..i_n {
                    a += w.w_ih[r * i_n + k] * x[k];
                }
                if t > 0 {
                    for k in 0..h_n {
                        a += w.w_hh[r * h_n + k] * h[k];
                    }
                }
                a
            };
            let pre: Vec<f32> = (0..4 * h_n).map(gate).collect();
            for j in 0..h_n {
                let (i, f) = (fast_sigmoid(pre[j]), fast_sigmoid(pre[h_n + j]));
                let (g, o) = (fast_tanh(pre[2 * h_n + j]), fast_sigmoid(pre[3 * h_n + j]));
                c[j] = f * c[j] + i * g;
                h[j] = o * fast_tanh(c[j]);
            }
        }
        (0..w.output)
            .map(|o| {
                let mut a = w.head_b[o];
                for k in 0..h_n {
                    a += w.head_w[o * h_n + k] * h[k];
                }
                a
            })
            .collect()
    }

    fn random_weights(rng: &mut StdRng, (input, hidden, output): (usize, usize, usize)) -> LstmWeights {
        let mut v = |n: usize| (0..n).map(|_| rng.gen_range(-0.4f32..0.4)).collect::<Vec<_>>();
        LstmWeights {
            input,
            hidden,
            output,
            w_ih: v(4 * hidden * input),
            w_hh: v(4 * hidden * hidden),
            b_ih: v(4 * hidden),
            b_hh: v(4 * hidden),
            head_w: v(output * hidden),
            head_b: v(output),
            skip_w: Vec::new(),
        }
    }

    #[test]
    fn the_paired_pass_gives_each_sequence_the_single_pass_bits() {
        let mut rng = StdRng::seed_from_u64(12);
        for shape in [(3, 64, 2), (3, 80, 1), (4, 20, 1), (2, 5, 3)] {
            let fused = random_weights(&mut rng, shape).fused();
            let mut seq = || (0..7 * shape.0).map(|_| rng.gen_range(-2.0f32..2.0)).collect::<Vec<f32>>();
            let (a, b) = (seq(), seq());
            let (mut single_a, mut single_b) = (vec![0.0; shape.2], vec![0.0; shape.2]);
            fused.forward(&a, &mut Scratch::default(), &mut single_a);
            fused.forward(&b, &mut Scratch::default(), &mut single_b);
            let (mut pair_a, mut pair_b) = (vec![0.0; shape.2], vec![0.0; shape.2]);
            fused.forward_pair([&a, &b], &mut Default::default(), [&mut pair_a, &mut pair_b]);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!((bits(&pair_a), bits(&pair_b)), (bits(&single_a), bits(&single_b)), "shape {shape:?}");
            let (mut narrow_a, mut narrow_b) = (vec![0.0; shape.2], vec![0.0; shape.2]);
            fused.forward_pair_portable::<{ GATE_BLOCK / 2 }>([&a, &b], &mut Default::default(), [&mut narrow_a, &mut narrow_b]);
            assert_eq!((bits(&narrow_a), bits(&narrow_b)), (bits(&single_a), bits(&single_b)), "shape {shape:?}: portable");
        }
    }

    #[test]
    fn isa_names_round_trip_and_the_widest_build_runs_here() {
        for isa in Isa::ALL {
            assert_eq!(Isa::from_name(isa.name()), Some(isa));
        }
        assert_eq!(Isa::from_name("sse9"), None);
        assert!(Isa::widest().available() && Isa::best().available());
    }

    #[test]
    fn the_blocked_pass_gives_the_plain_lstm_bit_for_bit_for_whole_and_padded_blocks() {
        let mut rng = StdRng::seed_from_u64(11);
        // hidden 64: one wide block; 80: a wide block and a narrow one; 20 and
        // 5: narrow blocks, the last one padded.
        for shape in [(3, 64, 2), (3, 80, 1), (4, 20, 1), (2, 5, 3)] {
            let w = random_weights(&mut rng, shape);
            let fused = w.fused();
            let seq: Vec<f32> = (0..7 * shape.0).map(|_| rng.gen_range(-2.0f32..2.0)).collect();
            let mut out = vec![0.0; shape.2];
            fused.forward(&seq, &mut Scratch::default(), &mut out);
            let plain = plain_forward(&w, &seq);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&out), bits(&plain), "shape {shape:?}: fused {out:?} plain {plain:?}");
            for isa in Isa::ALL {
                let mut built = vec![0.0; shape.2];
                if fused.forward_on(isa, &seq, &mut Scratch::default(), &mut built) {
                    assert_eq!(bits(&out), bits(&built), "shape {shape:?}: the {} build differs", isa.name());
                }
            }
            let mut wide = vec![0.0; shape.2];
            fused.forward_portable::<WIDE_GATE_BLOCK>(&seq, &mut Scratch::default(), &mut wide);
            assert_eq!(bits(&out), bits(&wide), "shape {shape:?}: wide and narrow blocks differ");
        }
    }
}
