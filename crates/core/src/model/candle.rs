//! candle-nn's LSTM + linear head over the same weights: the reference pass
//! (training, parity tests, `model.backend = candle`). Only with the `candle` feature.

use candle_core::{DType, Device, Tensor};
use candle_nn::{Module, RNN};

use std::collections::HashMap;

use super::fused::{LstmWeights, TENSOR_NAMES};

/// candle-nn's LSTM and a linear head over the same weights (reference path).
#[derive(Debug, Clone)]
pub struct CandleLstm {
    lstm: candle_nn::LSTM,
    head: candle_nn::Linear,
    /// The linear skip path, [O, S·I] (none while training the LSTM).
    skip: Option<Tensor>,
    input: usize,
}

impl CandleLstm {
    /// Builds the modules from a var builder holding `lstm.*` and `head.*`.
    pub fn new(vb: candle_nn::VarBuilder, input: usize, hidden: usize, output: usize) -> candle_core::Result<Self> {
        let lstm = candle_nn::lstm(input, hidden, candle_nn::LSTMConfig::default(), vb.pp("lstm"))?;
        let head = candle_nn::linear(hidden, output, vb.pp("head"))?;
        Ok(CandleLstm { lstm, head, skip: None, input })
    }

    /// Builds from flat weights.
    pub fn from_weights(w: &LstmWeights) -> candle_core::Result<Self> {
        let dev = Device::Cpu;
        let mut map = HashMap::new();
        for ((name, data), shape) in TENSOR_NAMES.iter().zip(w.tensors()).zip(LstmWeights::shapes(w.input, w.hidden, w.output)) {
            map.insert(name.to_string(), Tensor::from_slice(data, shape.as_slice(), &dev)?);
        }
        let vb = candle_nn::VarBuilder::from_tensors(map, DType::F32, &dev);
        let mut net = Self::new(vb, w.input, w.hidden, w.output)?;
        if !w.skip_w.is_empty() {
            net.skip = Some(Tensor::from_slice(&w.skip_w, (w.output, w.skip_inputs()), &dev)?);
        }
        Ok(net)
    }

    /// Batched forward: `x` is `[batch, steps, input]`; returns `[batch, output]`.
    pub fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let states = self.lstm.seq(x)?;
        let last = states.last().ok_or_else(|| candle_core::Error::Msg("empty sequence".into()))?;
        let head = self.head.forward(last.h())?;
        match &self.skip {
            Some(skip) => head + x.flatten_from(1)?.matmul(&skip.t()?)?,
            None => Ok(head),
        }
    }

    /// Single-sequence forward from a flat slice (`steps × input`).
    pub fn forward_one(&self, seq: &[f32]) -> candle_core::Result<Vec<f32>> {
        let steps = seq.len() / self.input;
        let x = Tensor::from_slice(seq, (1, steps, self.input), &Device::Cpu)?;
        self.forward(&x)?.flatten_all()?.to_vec1::<f32>()
    }
}
