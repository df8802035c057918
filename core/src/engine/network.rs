//! The network stage: the tract plan run on one pair image with the carried LSTM state
//! (the model contract: inputs `image`, `h0`, `c0`; outputs `pose` (eq. 3), `h1`, `c1`).

use std::vec::Vec;

use tract_onnx::prelude::*;

use super::Engine;
use crate::error::Error;

/// The LSTM state `(h, c)`.
pub(super) type State = (Tensor, Tensor);

/// [`Engine::network`]'s result: the raw 12 outputs and, for a recurrent model, the next
/// state `(h, c)` flattened.
pub type NetworkOutput = ([f32; 12], Option<(Vec<f32>, Vec<f32>)>);

pub(super) fn inference_error<E>(_: E) -> Error {
    Error::Inference
}

/// Zero `h`, `c` for a recurrent model of `(layers, hidden)`; `None` for a CNN-only one.
pub(super) fn zero_state(recurrent: Option<(usize, usize)>) -> Result<Option<State>, Error> {
    let Some((layers, hidden)) = recurrent else {
        return Ok(None);
    };
    let zero = || Tensor::zero::<f32>(&[layers, 1, hidden]).map_err(|_| Error::ModelMismatch);
    Ok(Some((zero()?, zero()?)))
}

/// Sets every element of the carried state to zero (no allocation).
pub(super) fn clear_state(state: &mut Option<State>) {
    if let Some((h, c)) = state.as_mut() {
        for t in [h, c] {
            if let Ok(mut v) = t.try_as_plain_ram_mut() {
                if let Ok(s) = v.as_slice_mut::<f32>() {
                    s.fill(0.0);
                }
            }
        }
    }
}

impl Engine {
    /// Stage 4, the network: the pair I_{k-1,k} copied into the `image` tensor and run with
    /// the carried state. Returns the raw 12 (eq. 3), the next state and the pair's scale.
    pub(super) fn run_pair(&mut self) -> Result<([f32; 12], Option<State>, f32), Error> {
        let pair = self.projector.pair().ok_or(Error::NoValidPoints)?;
        let scale = pair.scale();
        let mut image = Tensor::zero::<f32>(&self.image_shape).map_err(inference_error)?;
        {
            let mut view = image.try_as_plain_ram_mut().map_err(inference_error)?;
            pair.copy_to(view.as_slice_mut::<f32>().map_err(inference_error)?)?;
        }
        let (raw, state) = self.run_network(image)?;
        Ok((raw, state, scale))
    }

    /// The network on one pair image with the carried state: the raw 12 and the next state.
    /// A non-finite output is refused (`NonFinite`).
    pub(super) fn run_network(
        &mut self,
        image: Tensor,
    ) -> Result<([f32; 12], Option<State>), Error> {
        let inputs: TVec<TValue> = match &self.carried {
            Some((h, c)) => tvec![
                image.into_tvalue(),
                h.clone().into_tvalue(),
                c.clone().into_tvalue()
            ],
            None => tvec![image.into_tvalue()],
        };
        let outputs = self.state.run(inputs).map_err(inference_error)?;
        let pose_view = outputs
            .first()
            .ok_or(Error::Inference)?
            .try_as_plain_ram()
            .map_err(inference_error)?;
        let pose = pose_view.as_slice::<f32>().map_err(inference_error)?;
        let raw: [f32; 12] = pose.try_into().map_err(inference_error)?;
        if !raw.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite);
        }
        let state = match (&self.carried, outputs.get(1), outputs.get(2)) {
            (Some(_), Some(h), Some(c)) => Some((h.clone().into_tensor(), c.clone().into_tensor())),
            (Some(_), _, _) => return Err(Error::Inference),
            (None, _, _) => None,
        };
        Ok((raw, state))
    }

    /// The network alone, for verification against goldens: one pair image (`6H · W` floats,
    /// the contract's `image`) and a state (`h`, `c`, `layers · hidden` floats each; `None`
    /// for zeros, ignored by a CNN-only model) in; the raw 12 outputs (eq. 3) and the next
    /// state out. It neither reads nor changes the engine's own state, and it allocates: it
    /// is not the frame path.
    pub fn network(
        &mut self,
        image: &[f32],
        state: Option<(&[f32], &[f32])>,
    ) -> Result<NetworkOutput, Error> {
        let tensor = Tensor::from_shape(&self.image_shape, image).map_err(inference_error)?;
        let sized = |shape: &[usize], v: &[f32]| {
            Tensor::from_shape(shape, v).map_err(|_| Error::BufferSize)
        };
        let zero = |t: &Tensor| Tensor::zero::<f32>(t.shape()).map_err(inference_error);
        let run_state = match (self.carried.as_ref(), state) {
            (Some((h, c)), Some((sh, sc))) => Some((sized(h.shape(), sh)?, sized(c.shape(), sc)?)),
            (Some((h, c)), None) => Some((zero(h)?, zero(c)?)),
            (None, _) => None,
        };
        let saved = core::mem::replace(&mut self.carried, run_state);
        let result = self.run_network(tensor);
        self.carried = saved;
        let (raw, next) = result?;
        let flat = |t: &Tensor| -> Result<Vec<f32>, Error> {
            let view = t.try_as_plain_ram().map_err(inference_error)?;
            Ok(view.as_slice::<f32>().map_err(inference_error)?.to_vec())
        };
        let next = match next {
            Some((h, c)) => Some((flat(&h)?, flat(&c)?)),
            None => None,
        };
        Ok((raw, next))
    }

    /// One network run on `pair` (6H × W floats) without touching the carried state.
    pub(super) fn infer(&mut self, pair: &[f32]) -> Result<[f32; 12], Error> {
        let image = Tensor::from_shape(&self.image_shape, pair).map_err(inference_error)?;
        self.run_network(image).map(|(raw, _)| raw)
    }
}
