//! The alignment and network stages: the direct alignment of the pair's boresight planes
//! ([`crate::align`], for contract-2 models) and the tract plan run on the pair image, its
//! alignment features and the carried LSTM state (the model contract: inputs `image`,
//! `align`, `h0`, `c0`; outputs `pose` (eq. 3), `h1`, `c1`).

use std::vec::Vec;

use tract_onnx::prelude::*;

use super::stages::{self, Clock};
use super::{Engine, StageTimes};
use crate::align::FEATURES as ALIGN_FEATURES;
use crate::error::Error;
use crate::pose::{RawPose, RelativePose};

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
    /// Stages 4 and 5 on the pair: the alignment features, the network, and its pose in the
    /// model's frame; the raw 12, their rotation block, the next LSTM state and that pose.
    pub(super) fn infer_pair(
        &mut self,
        clock: &mut Clock,
        times: &mut StageTimes,
    ) -> Result<([f32; 12], RawPose, Option<State>, RelativePose), Error> {
        let align = self.align_pair()?;
        times.align_ns = clock.lap();
        let (raw, state, scale) = self.run_pair(align)?;
        times.inference_ns = clock.lap();

        let raw_pose = RawPose::from_eq3(&raw);
        let rule = self.info.translation_scale;
        let network = stages::to_model_pose(&raw_pose, rule, scale)?;
        times.so3_ns = clock.lap();
        Ok((raw, raw_pose, state, network))
    }

    /// Stage 4a, the alignment features of the served pair (`None` for a model without the
    /// `align` input). No allocation: the aligner's storage is the engine's.
    pub(super) fn align_pair(&mut self) -> Result<Option<[f32; ALIGN_FEATURES]>, Error> {
        let Some(aligner) = self.aligner.as_mut() else {
            return Ok(None);
        };
        let pair = self.projector.pair().ok_or(Error::NoValidPoints)?;
        aligner.features(pair.older(), pair.newer()).map(Some)
    }

    /// Stage 4b, the network: the pair I_{k-1,k} copied into the `image` tensor and run with
    /// its alignment features and the carried state. Returns the raw 12 (eq. 3), the next
    /// state and the pair's scale.
    pub(super) fn run_pair(
        &mut self,
        align: Option<[f32; ALIGN_FEATURES]>,
    ) -> Result<([f32; 12], Option<State>, f32), Error> {
        let pair = self.projector.pair().ok_or(Error::NoValidPoints)?;
        let scale = pair.scale();
        // The engine's own image tensor, made at init and written in place: tract drops its
        // references when a run ends, so it is exclusive again here. Should it not be, a new
        // one is made (an allocation, never a wrong input).
        if Arc::get_mut(&mut self.image).is_none() {
            let fresh = Tensor::zero::<f32>(self.image.shape()).map_err(inference_error)?;
            self.image = Arc::new(fresh);
        }
        {
            let t = Arc::get_mut(&mut self.image).ok_or(Error::Inference)?;
            let mut view = t.try_as_plain_ram_mut().map_err(inference_error)?;
            pair.copy_to(view.as_slice_mut::<f32>().map_err(inference_error)?)?;
        }
        let image = TValue::from_const(Arc::clone(&self.image));
        let (raw, state) = self.run_network(image, align.as_ref().map(|a| &a[..]))?;
        Ok((raw, state, scale))
    }

    /// The network on one pair image, its alignment features (required by a contract-2
    /// model, ignored otherwise) and the carried state: the raw 12 and the next state. A
    /// non-finite output is refused (`NonFinite`).
    pub(super) fn run_network(
        &mut self,
        image: TValue,
        align: Option<&[f32]>,
    ) -> Result<([f32; 12], Option<State>), Error> {
        let mut inputs: TVec<TValue> = tvec![image];
        if self.aligner.is_some() {
            let features = align.ok_or(Error::BufferSize)?;
            let t = Tensor::from_shape(&[1, ALIGN_FEATURES], features)
                .map_err(|_| Error::BufferSize)?;
            inputs.push(t.into_tvalue());
        }
        if let Some((h, c)) = &self.carried {
            inputs.push(h.clone().into_tvalue());
            inputs.push(c.clone().into_tvalue());
        }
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

    /// The alignment features of one pair image (`6H · W` floats, the contract's `image`),
    /// for verification against goldens; `None` for a model without the `align` input.
    /// It does not touch the engine's pair or state.
    pub fn align_features(
        &mut self,
        image: &[f32],
    ) -> Result<Option<[f32; ALIGN_FEATURES]>, Error> {
        let Some(aligner) = self.aligner.as_mut() else {
            return Ok(None);
        };
        if image.len() != self.cfg.projection.pair_len() {
            return Err(Error::BufferSize);
        }
        let (older, newer) = image.split_at(image.len() / 2);
        aligner.features(older, newer).map(Some)
    }

    /// The network alone, for verification against goldens: one pair image (`6H · W` floats,
    /// the contract's `image`), its alignment features (`None`: computed from the image by
    /// [`Engine::align_features`]; ignored by a model without the `align` input) and a state
    /// (`h`, `c`, `layers · hidden` floats each; `None` for zeros, ignored by a CNN-only
    /// model) in; the raw 12 outputs (eq. 3) and the next state out. It neither reads nor
    /// changes the engine's own state, and it allocates: it is not the frame path.
    pub fn network_with_align(
        &mut self,
        image: &[f32],
        align: Option<&[f32]>,
        state: Option<(&[f32], &[f32])>,
    ) -> Result<NetworkOutput, Error> {
        let computed = match align {
            Some(_) => None,
            None => self.align_features(image)?,
        };
        let align = align.or(computed.as_ref().map(|a| &a[..]));
        let tensor = Tensor::from_shape(self.image.shape(), image).map_err(inference_error)?;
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
        let result = self.run_network(tensor.into_tvalue(), align);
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

    /// [`Engine::network_with_align`] with the features computed from the image.
    pub fn network(
        &mut self,
        image: &[f32],
        state: Option<(&[f32], &[f32])>,
    ) -> Result<NetworkOutput, Error> {
        self.network_with_align(image, None, state)
    }

    /// One network run on `pair` (6H × W floats), its features computed from it, without
    /// touching the carried state.
    pub(super) fn infer(&mut self, pair: &[f32]) -> Result<[f32; 12], Error> {
        let align = self.align_features(pair)?;
        let image = Tensor::from_shape(self.image.shape(), pair).map_err(inference_error)?;
        self.run_network(image.into_tvalue(), align.as_ref().map(|a| &a[..]))
            .map(|(raw, _)| raw)
    }
}
