//! The candle plumbing of training: variable maps (seeded or from given
//! weights) and back to [`LstmWeights`], examples as tensors, predictions in
//! target units, and the optimizer.

use candle_core::{Device, Tensor, Var};
use candle_nn::{Optimizer, VarMap};
use rand::Rng;

use super::example::Example;
use dvl_gapfill_core::model::{CandleLstm, LstmWeights, TENSOR_NAMES};

pub(super) fn seeded_varmap(rng: &mut rand::rngs::StdRng, input: usize, hidden: usize, output: usize) -> candle_core::Result<VarMap> {
    let vm = VarMap::new();
    let bound = 1.0 / (hidden as f64).sqrt();
    let shapes = LstmWeights::shapes(input, hidden, output);
    {
        let mut data = vm.data().lock().map_err(|_| candle_core::Error::Msg("varmap lock poisoned".into()))?;
        for (name, shape) in TENSOR_NAMES.iter().zip(shapes) {
            let n: usize = shape.iter().product();
            let v: Vec<f32> = (0..n).map(|_| rng.gen_range(-bound..bound) as f32).collect();
            let t = Tensor::from_vec(v, shape.as_slice(), &Device::Cpu)?;
            data.insert(name.to_string(), Var::from_tensor(&t)?);
        }
    }
    Ok(vm)
}

/// A VarMap holding `w` (fine-tuning start).
pub(super) fn varmap_of(w: &LstmWeights) -> candle_core::Result<VarMap> {
    let vm = VarMap::new();
    let shapes = LstmWeights::shapes(w.input, w.hidden, w.output);
    {
        let mut data = vm.data().lock().map_err(|_| candle_core::Error::Msg("varmap lock poisoned".into()))?;
        for ((name, shape), values) in TENSOR_NAMES.iter().zip(shapes).zip(w.tensors()) {
            let t = Tensor::from_slice(values, shape.as_slice(), &Device::Cpu)?;
            data.insert(name.to_string(), Var::from_tensor(&t)?);
        }
    }
    Ok(vm)
}

pub(super) fn weights_of(vm: &VarMap, input: usize, hidden: usize, output: usize) -> candle_core::Result<LstmWeights> {
    let data = vm.data().lock().map_err(|_| candle_core::Error::Msg("varmap lock poisoned".into()))?;
    let get = |n: &str| -> candle_core::Result<Vec<f32>> {
        data.get(n).ok_or_else(|| candle_core::Error::Msg(format!("missing var {n}")))?.as_tensor().flatten_all()?.to_vec1::<f32>()
    };
    Ok(LstmWeights {
        input,
        hidden,
        output,
        w_ih: get(TENSOR_NAMES[0])?,
        w_hh: get(TENSOR_NAMES[1])?,
        b_ih: get(TENSOR_NAMES[2])?,
        b_hh: get(TENSOR_NAMES[3])?,
        head_w: get(TENSOR_NAMES[4])?,
        head_b: get(TENSOR_NAMES[5])?,
        skip_w: Vec::new(),
    })
}

pub(super) fn to_tensor(ex: &[Example], steps: usize, feats: usize, scale: &[f64]) -> candle_core::Result<(Tensor, Tensor)> {
    let k = scale.len();
    let x: Vec<f32> = ex.iter().flat_map(|e| e.seq.iter().copied()).collect();
    let y: Vec<f32> = ex.iter().flat_map(|e| e.target.iter().enumerate().map(|(j, t)| (t / scale[j]) as f32)).collect();
    Ok((Tensor::from_vec(x, (ex.len(), steps, feats), &Device::Cpu)?, Tensor::from_vec(y, (ex.len(), k), &Device::Cpu)?))
}

pub(super) fn predict_all(net: &CandleLstm, x: &Tensor, scale: &[f64]) -> candle_core::Result<Vec<Vec<f64>>> {
    let out = net.forward(x)?.to_vec2::<f32>()?;
    Ok(out.into_iter().map(|row| row.iter().zip(scale).map(|(o, s)| *o as f64 * s).collect()).collect())
}

/// Why the optimizer could not be built.
pub(super) enum OptimizerError {
    Lock,
    Candle(candle_core::Error),
}

/// AdamW without weight decay over the VarMap's variables, sorted by name
/// (the VarMap's own order is a HashMap's).
pub(super) fn optimizer(vm: &VarMap, lr: f64) -> Result<candle_nn::AdamW, OptimizerError> {
    let mut vars: Vec<(String, Var)> =
        vm.data().lock().map_err(|_| OptimizerError::Lock)?.iter().map(|(n, v)| (n.clone(), v.clone())).collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    candle_nn::AdamW::new(
        vars.into_iter().map(|(_, v)| v).collect(),
        candle_nn::ParamsAdamW { lr, weight_decay: 0.0, ..Default::default() },
    )
    .map_err(OptimizerError::Candle)
}
