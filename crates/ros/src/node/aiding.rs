//! The aiding subscriptions of the live node: the depth topic and the
//! attitude topic, each of the message type its source names, as streams of
//! the events [`crate::pipeline::NodeCore`] takes.

use std::pin::Pin;

use futures::{Stream, StreamExt};

use super::{qos_profile, subscribe, NodeError};
use crate::params::{DepthConfig, NodeConfig};
use crate::pipeline::attitude::{AttitudeEvent, AttitudeMessage, AttitudeVisitor};
use crate::pipeline::input::{DepthEvent, DepthMessage, DepthVisitor};

pub(super) type DepthStream<'a> = Pin<Box<dyn Stream<Item = DepthEvent> + 'a>>;

/// A depth subscription of any depth message type.
pub(super) trait DepthSubscription {
    /// Its messages as depth events under `config`.
    fn events<'s>(&'s self, config: &'s DepthConfig) -> DepthStream<'s>;
}

impl<T: DepthMessage> DepthSubscription for ros2_client::Subscription<T> {
    fn events<'s>(&'s self, config: &'s DepthConfig) -> DepthStream<'s> {
        Box::pin(self.async_stream().filter_map(move |r| {
            let event = r.ok().map(|(m, _)| m.event(config));
            async move { event }
        }))
    }
}

/// Subscribes to the depth topic with message type `T`
/// ([`DepthSource::visit`](crate::pipeline::input::DepthSource::visit)).
pub(super) struct DepthInput<'a> {
    pub(super) node: &'a mut ros2_client::Node,
    pub(super) config: &'a NodeConfig,
}

impl DepthVisitor for DepthInput<'_> {
    type Output = Result<Box<dyn DepthSubscription>, NodeError>;
    fn visit<T: DepthMessage>(self) -> Self::Output {
        let sub = subscribe::<T>(self.node, &self.config.depth.topic, &qos_profile(&self.config.qos_in), "depth")?;
        Ok(Box::new(sub))
    }
}

pub(super) type AttitudeStream<'a> = Pin<Box<dyn Stream<Item = AttitudeEvent> + 'a>>;

/// An attitude subscription of any attitude message type.
pub(super) trait AttitudeSubscription {
    /// Its messages as attitude events.
    fn events(&self) -> AttitudeStream<'_>;
}

impl<T: AttitudeMessage> AttitudeSubscription for ros2_client::Subscription<T> {
    fn events(&self) -> AttitudeStream<'_> {
        Box::pin(self.async_stream().filter_map(|r| {
            let event = r.ok().map(|(m, _)| m.event());
            async move { event }
        }))
    }
}

/// Subscribes to the attitude topic with message type `T`
/// ([`AttitudeSource::visit`](crate::pipeline::attitude::AttitudeSource::visit)).
pub(super) struct AttitudeInput<'a> {
    pub(super) node: &'a mut ros2_client::Node,
    pub(super) config: &'a NodeConfig,
}

impl AttitudeVisitor for AttitudeInput<'_> {
    type Output = Result<Box<dyn AttitudeSubscription>, NodeError>;
    fn visit<T: AttitudeMessage>(self) -> Self::Output {
        let sub = subscribe::<T>(self.node, &self.config.attitude.topic, &qos_profile(&self.config.qos_in), "attitude")?;
        Ok(Box::new(sub))
    }
}

/// The aiding inputs' event streams (pending when not configured).
pub(super) struct Aiding<'a> {
    pub(super) depth: DepthStream<'a>,
    pub(super) attitude: AttitudeStream<'a>,
}
