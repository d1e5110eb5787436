//! The fused f32 LSTM forward pass (input projection hoisted, branch-free
//! rational tanh/sigmoid, AVX2 where the CPU has it): the hot path.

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
pub const SKIP_TENSOR: &str = "skip.weight";

/// Tensor names in the file.
pub const TENSOR_NAMES: [&str; 6] =
    ["lstm.weight_ih_l0", "lstm.weight_hh_l0", "lstm.bias_ih_l0", "lstm.bias_hh_l0", "head.weight", "head.bias"];

/// Precomputed layout for the fused forward pass.
#[derive(Debug, Clone)]
pub struct FusedLstm {
    input: usize,
    hidden: usize,
    output: usize,
    /// W_ih transposed: [I][4H]
    w_ih_t: Vec<f32>,
    /// W_hh transposed: [H][4H]
    w_hh_t: Vec<f32>,
    /// b_ih + b_hh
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
pub fn fast_tanh(x: f32) -> f32 {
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
pub fn fast_sigmoid(x: f32) -> f32 {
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
    pub fn skip_inputs(&self) -> usize {
        self.skip_w.len() / self.output.max(1)
    }

    /// The fused, transposed layout for [`FusedLstm::forward`].
    pub fn fused(&self) -> FusedLstm {
        let g = 4 * self.hidden;
        let mut w_ih_t = vec![0.0; self.input * g];
        for r in 0..g {
            for c in 0..self.input {
                w_ih_t[c * g + r] = self.w_ih[r * self.input + c];
            }
        }
        let mut w_hh_t = vec![0.0; self.hidden * g];
        for r in 0..g {
            for c in 0..self.hidden {
                w_hh_t[c * g + r] = self.w_hh[r * self.hidden + c];
            }
        }
        let bias = self.b_ih.iter().zip(&self.b_hh).map(|(a, b)| a + b).collect();
        FusedLstm {
            input: self.input,
            hidden: self.hidden,
            output: self.output,
            w_ih_t,
            w_hh_t,
            bias,
            head_w: self.head_w.clone(),
            head_b: self.head_b.clone(),
            skip_w: self.skip_w.clone(),
            head_reads_lstm: self.head_w.iter().any(|w| *w != 0.0),
        }
    }
}

impl FusedLstm {
    /// Runs the LSTM over `seq` (`steps × input`, row-major, normalized) and the
    /// head on the last hidden state, plus the linear skip path over the whole
    /// `seq` when there is one (the caller checks its length); writes `output`
    /// values into `out`.
    /// Uses AVX2 when the CPU has it (same arithmetic, wider lanes). With an
    /// all-zero head the recurrence is skipped: its hidden state (bounded, so
    /// finite for finite input) is multiplied by zeros only.
    pub fn forward(&self, seq: &[f32], scratch: &mut Scratch, out: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { self.forward_avx2(seq, scratch, out) };
                return;
            }
        }
        self.forward_portable(seq, scratch, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn forward_avx2(&self, seq: &[f32], scratch: &mut Scratch, out: &mut [f32]) {
        self.forward_portable(seq, scratch, out)
    }

    #[inline(always)]
    fn forward_portable(&self, seq: &[f32], scratch: &mut Scratch, out: &mut [f32]) {
        let (i_n, h_n) = (self.input, self.hidden);
        let g_n = 4 * h_n;
        scratch.gates.resize(g_n, 0.0);
        scratch.h.clear();
        scratch.h.resize(h_n, 0.0);
        scratch.c.clear();
        scratch.c.resize(h_n, 0.0);
        let steps = if self.head_reads_lstm { seq.len() / i_n.max(1) } else { 0 };
        for t in 0..steps {
            let gates = &mut scratch.gates;
            gates.copy_from_slice(&self.bias);
            let x = &seq[t * i_n..(t + 1) * i_n];
            for (c, &xc) in x.iter().enumerate() {
                let col = &self.w_ih_t[c * g_n..(c + 1) * g_n];
                for (g, w) in gates.iter_mut().zip(col) {
                    *g += w * xc;
                }
            }
            if t > 0 {
                for c in 0..h_n {
                    let hc = scratch.h[c];
                    let col = &self.w_hh_t[c * g_n..(c + 1) * g_n];
                    for (g, w) in gates.iter_mut().zip(col) {
                        *g += w * hc;
                    }
                }
            }
            let (ifg, rest) = gates.split_at_mut(2 * h_n);
            let (gg, og) = rest.split_at_mut(h_n);
            for x in ifg.iter_mut().chain(og.iter_mut()) {
                *x = fast_sigmoid(*x);
            }
            for x in gg.iter_mut() {
                *x = fast_tanh(*x);
            }
            let (ig, fg) = ifg.split_at(h_n);
            for j in 0..h_n {
                let c = fg[j] * scratch.c[j] + ig[j] * gg[j];
                scratch.c[j] = c;
                scratch.h[j] = og[j] * fast_tanh(c);
            }
        }
        for (o, slot) in out.iter_mut().enumerate().take(self.output) {
            let row = &self.head_w[o * h_n..(o + 1) * h_n];
            let mut acc = self.head_b[o];
            for (w, h) in row.iter().zip(&scratch.h) {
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

    /// Input features per step.
    pub fn input_size(&self) -> usize {
        self.input
    }

    /// Number of outputs.
    pub fn output_size(&self) -> usize {
        self.output
    }
}
