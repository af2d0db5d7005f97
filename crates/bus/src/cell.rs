//! A cell's node, its ports, and the cleanup of dead processes' resources.

use core::marker::PhantomData;
use core::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::node::{NodeCleanupFailure, NodeCreationFailure, NodeListFailure, NodeView};
use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::update_connections::{ConnectionFailure, UpdateConnections};
use iceoryx2::port::{LoanError, SendError};
use iceoryx2::prelude::{
    AttributeVerifier, MessagingPattern, Node, NodeBuilder, NodeName, NodeState, Service,
    ServiceName, SignalHandlingMode, ipc,
};
use iceoryx2::service::attribute::{AttributeKey, AttributeSet, AttributeValue};
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};

use crate::error::{
    CellOpenError, EventError, NodeListError, PortError, PublishError, ReceiveError,
    StaleCleanupError,
};
use crate::messages::Process;
use crate::topic::{
    CLIENT_BUFFER, EVENT_LAYOUT_HASH, LAYOUT_KEY, MAX_NODES, SERVICE_PREFIX, Topic, format_hash,
    parse_hash,
};

/// Longest cell name.
pub const MAX_CELL_NAME_LEN: usize = 32;

/// Longest event name ([`Cell::notifier`]).
pub const MAX_EVENT_NAME_LEN: usize = 64;

/// Notifiers, and listeners, an event service admits.
pub const MAX_EVENT_PORTS: usize = 16;

/// Samples a subscriber may hold at once; this crate copies each one out and releases it.
const MAX_BORROWED: usize = 2;

/// Checks a cell name: 1 to [`MAX_CELL_NAME_LEN`] characters from `[a-z0-9_-]`.
///
/// # Errors
/// What is wrong with the name.
pub fn validate_cell_name(name: &str) -> Result<(), &'static str> {
    if name.is_empty() {
        Err("it is empty")
    } else if name.len() > MAX_CELL_NAME_LEN {
        Err("it is too long")
    } else if !name
        .bytes()
        .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'-')
    {
        Err("it has a character outside [a-z0-9_-]")
    } else {
        Ok(())
    }
}

fn validate_event_name(name: &str) -> Result<(), &'static str> {
    if name.is_empty() {
        Err("it is empty")
    } else if name.len() > MAX_EVENT_NAME_LEN {
        Err("it is too long")
    } else if name.starts_with('/') || name.ends_with('/') || name.contains("//") {
        Err("it has an empty path segment")
    } else if !name.bytes().all(|b| {
        b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'-' || b == b'/'
    }) {
        Err("it has a character outside [a-z0-9_/-]")
    } else {
        Ok(())
    }
}

/// The service name of topic `T` in cell `cell`: `dqcell/<cell>/<T::NAME>`.
#[must_use]
pub fn service_name<T: Topic>(cell: &str) -> String {
    format!("{SERVICE_PREFIX}/{cell}/{}", T::NAME)
}

/// The service name of event `name` in cell `cell`: `dqcell/<cell>/event/<name>`.
#[must_use]
pub fn event_service_name(cell: &str, name: &str) -> String {
    format!("{SERVICE_PREFIX}/{cell}/event/{name}")
}

/// The node name of `process` in cell `cell`: `<cell>/<process>`.
#[must_use]
pub fn node_name(cell: &str, process: Process) -> String {
    format!("{cell}/{}", process.name())
}

/// What a removal of dead nodes' resources did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StaleCleanup {
    /// Dead nodes whose resources were removed.
    pub removed: usize,
    /// Dead nodes whose resources could not be removed (no permission, another iceoryx2
    /// version); iceoryx2 logs why.
    pub failed: usize,
}

/// A node seen by [`Cell::alive_nodes`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// The node name, `<cell>/<process>`.
    pub name: String,
    /// The process, if the name's last part is one.
    pub process: Option<Process>,
    /// The operating system's process id.
    pub pid: i32,
    /// The executable's file name.
    pub executable: String,
}

/// The iceoryx2 configuration of every cell: the global one (file or defaults), except that a
/// new node does not clean up dead nodes by itself, because [`Cell::open`] does it and counts.
fn cell_config() -> Config {
    let mut config = Config::global_config().clone();
    config.global.node.cleanup_dead_nodes_on_creation = false;
    config
}

fn list_error(e: NodeListFailure) -> NodeListError {
    match e {
        NodeListFailure::InsufficientPermissions => NodeListError::PermissionDenied,
        NodeListFailure::Interrupt => NodeListError::Interrupted,
        NodeListFailure::InternalError => NodeListError::Internal,
    }
}

/// Removes the resources of dead nodes whose name `keep` accepts (`None`: a node whose details
/// cannot be read).
fn remove_dead_nodes(
    config: &Config,
    keep: impl Fn(Option<&str>) -> bool,
) -> Result<StaleCleanup, NodeListError> {
    let mut dead = Vec::new();
    Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            let name = view
                .details()
                .as_ref()
                .map(|d| d.name().as_str().to_owned());
            if keep(name.as_deref()) {
                dead.push(view);
            }
        }
        iceoryx2::prelude::CallbackProgression::Continue
    })
    .map_err(list_error)?;
    let mut report = StaleCleanup::default();
    for view in dead {
        match view.try_remove_stale_resources() {
            Ok(()) => report.removed += 1,
            // someone else removed or is removing them: not ours to count
            Err(
                NodeCleanupFailure::ResourcesAlreadyCleanedUp
                | NodeCleanupFailure::AnotherInstanceIsCleaningUpTheNode,
            ) => {}
            Err(_) => report.failed += 1,
        }
    }
    Ok(report)
}

/// One process's attachment to a cell: an iceoryx2 node named `<cell>/<process>`.
///
/// Ports created from it ([`Publisher`], [`Subscriber`], [`Notifier`], [`Listener`]) do not
/// borrow it and keep working if it is dropped first.
#[derive(Debug)]
pub struct Cell {
    node: Node<ipc::Service>,
    name: String,
    process: Process,
    stale: StaleCleanup,
}

impl Cell {
    /// Opens cell `cell_name` as `process`.
    ///
    /// First removes the resources that dead nodes (processes killed without cleaning up) left
    /// in shared memory, of any cell, as iceoryx2 would itself; [`Cell::stale_removed`] says how
    /// many. The node does not touch signal handlers (`SignalHandlingMode::Disabled`): install
    /// your own (ctrlc) before or after.
    ///
    /// # Errors
    /// [`CellOpenError::InvalidCellName`] for a name outside `[a-z0-9_-]{1,32}`; the others when
    /// iceoryx2's shared memory is unusable.
    pub fn open(cell_name: &str, process: Process) -> Result<Cell, CellOpenError> {
        validate_cell_name(cell_name).map_err(|reason| CellOpenError::InvalidCellName {
            name: cell_name.to_owned(),
            reason,
        })?;
        let config = cell_config();
        let stale = remove_dead_nodes(&config, |_| true).map_err(|e| match e {
            NodeListError::PermissionDenied => CellOpenError::PermissionDenied,
            NodeListError::Interrupted => CellOpenError::Interrupted,
            NodeListError::Internal => CellOpenError::ShmUnavailable {
                detail: "listing the nodes failed".to_owned(),
            },
        })?;
        let name = node_name(cell_name, process);
        let node_name = NodeName::new(&name).map_err(|_| CellOpenError::InvalidCellName {
            name: cell_name.to_owned(),
            reason: "iceoryx2 refuses it as a node name",
        })?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| match e {
                NodeCreationFailure::InsufficientPermissions => CellOpenError::PermissionDenied,
                NodeCreationFailure::SystemCorrupted => CellOpenError::Corrupted,
                NodeCreationFailure::InternalError
                | NodeCreationFailure::UnableToGenerateUniqueNodeId => {
                    CellOpenError::ShmUnavailable {
                        detail: e.to_string(),
                    }
                }
            })?;
        Ok(Cell {
            node,
            name: cell_name.to_owned(),
            process,
            stale,
        })
    }

    /// The cell name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The process this cell was opened as.
    #[must_use]
    pub fn process(&self) -> Process {
        self.process
    }

    /// What [`Cell::open`] removed of dead nodes' resources.
    #[must_use]
    pub fn stale_removed(&self) -> StaleCleanup {
        self.stale
    }

    /// The iceoryx2 node, for what this crate does not wrap (a `WaitSet`, other services).
    #[must_use]
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// The service name of topic `T` in this cell.
    #[must_use]
    pub fn service_name<T: Topic>(&self) -> String {
        service_name::<T>(&self.name)
    }

    fn iox_service_name(&self, service: &str) -> Result<ServiceName, String> {
        ServiceName::new(service).map_err(|e| format!("invalid service name: {e}"))
    }

    /// A publisher of topic `T`, creating the service if no one has yet.
    ///
    /// # Errors
    /// [`PortError::IncompatibleLayout`] when the service exists with another message layout,
    /// [`PortError::TooManyPublishers`] when the topic has its writers already, and the others.
    pub fn publisher<T: Topic>(&self) -> Result<Publisher<T>, PortError> {
        let service = self.service_name::<T>();
        let factory = self.open_pubsub::<T>(&service)?;
        let port = factory
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| {
                use iceoryx2::port::publisher::PublisherCreateError as E;
                match e {
                    E::ExceedsMaxSupportedPublishers => PortError::TooManyPublishers {
                        service: service.clone(),
                        max: T::SETTINGS.max_publishers,
                    },
                    E::UnableToCreateDataSegment => PortError::ShmUnavailable {
                        service: service.clone(),
                        detail: e.to_string(),
                    },
                    _ => PortError::Internal {
                        service: service.clone(),
                        detail: e.to_string(),
                    },
                }
            })?;
        Ok(Publisher {
            port,
            service,
            sequence: 0,
        })
    }

    /// A subscriber of topic `T`, creating the service if no one has yet. On a topic with
    /// history it receives the last sample when the publisher next publishes or calls
    /// [`Publisher::update_connections`].
    ///
    /// # Errors
    /// As [`Cell::publisher`]; [`PortError::TooManySubscribers`] when the topic is full.
    pub fn subscriber<T: Topic>(&self) -> Result<Subscriber<T>, PortError> {
        let service = self.service_name::<T>();
        let factory = self.open_pubsub::<T>(&service)?;
        let s = T::SETTINGS;
        // a client's queue is deeper: it polls rarely (the cell's processes keep their own); so
        // is the gateway's, which polls as a client does
        let buffer = if matches!(self.process, Process::Client | Process::Gateway) {
            s.buffer.max(CLIENT_BUFFER)
        } else {
            s.buffer
        };
        let port = factory
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| {
                use iceoryx2::port::subscriber::SubscriberCreateError as E;
                match e {
                    E::ExceedsMaxSupportedSubscribers => PortError::TooManySubscribers {
                        service: service.clone(),
                        max: T::SETTINGS.max_subscribers,
                    },
                    _ => PortError::Internal {
                        service: service.clone(),
                        detail: e.to_string(),
                    },
                }
            })?;
        Ok(Subscriber {
            port,
            service,
            _topic: PhantomData,
        })
    }

    fn open_pubsub<T: Topic>(
        &self,
        service: &str,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
        PortError,
    > {
        let internal = |detail: String| PortError::Internal {
            service: service.to_owned(),
            detail,
        };
        let name = self.iox_service_name(service).map_err(internal)?;
        let verifier = layout_verifier(T::LAYOUT_HASH).map_err(internal)?;
        let s = T::SETTINGS;
        self.node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .history_size(s.history)
            .subscriber_max_buffer_size(s.buffer.max(CLIENT_BUFFER))
            .subscriber_max_borrowed_samples(MAX_BORROWED)
            .max_publishers(s.max_publishers)
            .max_subscribers(s.max_subscribers)
            .max_nodes(MAX_NODES)
            .enable_safe_overflow(true)
            .open_or_create_with_attributes(&verifier)
            .map_err(|e| {
                self.pubsub_error(
                    service,
                    &name,
                    T::LAYOUT_HASH,
                    MessagingPattern::PublishSubscribe,
                    e,
                )
            })
    }

    /// The layout hash a service was created with, read from its attributes.
    fn their_hash(&self, name: &ServiceName, pattern: MessagingPattern) -> Option<u64> {
        let details = ipc::Service::details(name, self.node.config(), pattern).ok()??;
        hash_attribute(details.static_details.attributes())
    }

    fn pubsub_error(
        &self,
        service: &str,
        name: &ServiceName,
        ours: u64,
        pattern: MessagingPattern,
        e: PublishSubscribeOpenOrCreateError,
    ) -> PortError {
        use PublishSubscribeCreateError as C;
        use PublishSubscribeOpenError as O;
        let service = service.to_owned();
        let settings = |setting| PortError::IncompatibleSettings {
            service: service.clone(),
            setting,
        };
        match e {
            PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(o) => match o {
                O::IncompatibleTypes | O::IncompatibleAttributes => PortError::IncompatibleLayout {
                    theirs: self.their_hash(name, pattern),
                    service,
                    ours,
                },
                O::IncompatibleMessagingPattern => settings("messaging pattern"),
                O::DoesNotSupportRequestedMinBufferSize => settings("subscriber buffer size"),
                O::DoesNotSupportRequestedMinHistorySize => settings("history size"),
                O::DoesNotSupportRequestedMinSubscriberBorrowedSamples => {
                    settings("number of borrowed samples")
                }
                O::DoesNotSupportRequestedAmountOfPublishers => settings("maximum of publishers"),
                O::DoesNotSupportRequestedAmountOfSubscribers => settings("maximum of subscribers"),
                O::DoesNotSupportRequestedAmountOfNodes => settings("maximum of nodes"),
                O::IncompatibleOverflowBehavior => settings("overflow behaviour"),
                O::ExceedsMaxNumberOfNodes => PortError::TooManyNodes { service },
                O::HangsInCreation | O::IsMarkedForDestruction | O::DoesNotExist => {
                    PortError::Busy { service }
                }
                O::ServiceInCorruptedState => PortError::Corrupted { service },
                O::InsufficientPermissions => PortError::PermissionDenied { service },
                O::VersionMismatch => PortError::IceoryxVersionMismatch { service },
                O::Interrupt => PortError::Interrupted { service },
                O::InternalFailure
                | O::UnableToCreateServiceTag
                | O::UnableToAcquireTypeDefinition
                | O::InvalidTypeDefinition => PortError::Internal {
                    service,
                    detail: o.to_string(),
                },
            },
            PublishSubscribeOpenOrCreateError::PublishSubscribeCreateError(c) => match c {
                C::AlreadyExists | C::IsBeingCreatedByAnotherInstance | C::HangsInCreation => {
                    PortError::Busy { service }
                }
                C::ServiceInCorruptedState => PortError::Corrupted { service },
                C::InsufficientPermissions => PortError::PermissionDenied { service },
                C::Interrupt => PortError::Interrupted { service },
                C::SubscriberBufferMustBeLargerThanHistorySize
                | C::InternalFailure
                | C::UnableToCreateServiceTag
                | C::ServiceConfigCouldNotBeCreated
                | C::UnableToAcquireTypeDefinition
                | C::InvalidTypeDefinition
                | C::UnableToGenerateUniqueServiceId => PortError::Internal {
                    service,
                    detail: c.to_string(),
                },
            },
            PublishSubscribeOpenOrCreateError::SystemInFlux => PortError::Busy { service },
        }
    }

    fn open_event(
        &self,
        event: &str,
    ) -> Result<
        (
            String,
            iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
        ),
        EventError,
    > {
        validate_event_name(event).map_err(|reason| EventError::InvalidName {
            name: event.to_owned(),
            reason,
        })?;
        let service = event_service_name(&self.name, event);
        let internal = |detail: String| EventError::Internal {
            service: service.clone(),
            detail,
        };
        let name = self.iox_service_name(&service).map_err(internal)?;
        let verifier = layout_verifier(EVENT_LAYOUT_HASH).map_err(internal)?;
        let factory = self
            .node
            .service_builder(&name)
            .event()
            .max_notifiers(MAX_EVENT_PORTS)
            .max_listeners(MAX_EVENT_PORTS)
            .max_nodes(MAX_NODES)
            .open_or_create_with_attributes(&verifier)
            .map_err(|e| self.event_error(&service, &name, e))?;
        Ok((service, factory))
    }

    fn event_error(
        &self,
        service: &str,
        name: &ServiceName,
        e: EventOpenOrCreateError,
    ) -> EventError {
        use EventCreateError as C;
        use EventOpenError as O;
        let service = service.to_owned();
        match e {
            EventOpenOrCreateError::EventOpenError(o) => match o {
                O::IncompatibleAttributes => EventError::IncompatibleLayout {
                    theirs: self.their_hash(name, MessagingPattern::Event),
                    service,
                    ours: EVENT_LAYOUT_HASH,
                },
                O::IncompatibleMessagingPattern
                | O::IncompatibleDeadline
                | O::IncompatibleNotifierCreatedEvent
                | O::IncompatibleNotifierDroppedEvent
                | O::IncompatibleNotifierDeadEvent
                | O::DoesNotSupportRequestedAmountOfNotifiers
                | O::DoesNotSupportRequestedAmountOfListeners
                | O::DoesNotSupportRequestedMaxEventId
                | O::DoesNotSupportRequestedAmountOfNodes => {
                    EventError::IncompatibleSettings { service }
                }
                O::ExceedsMaxNumberOfNodes => EventError::TooManyPorts { service },
                O::HangsInCreation | O::IsMarkedForDestruction | O::DoesNotExist => {
                    EventError::Busy { service }
                }
                O::ServiceInCorruptedState => EventError::Corrupted { service },
                O::InsufficientPermissions => EventError::PermissionDenied { service },
                O::Interrupt => EventError::Interrupted { service },
                O::VersionMismatch | O::InternalFailure | O::UnableToCreateServiceTag => {
                    EventError::Internal {
                        service,
                        detail: o.to_string(),
                    }
                }
            },
            EventOpenOrCreateError::EventCreateError(c) => match c {
                C::AlreadyExists | C::IsBeingCreatedByAnotherInstance => {
                    EventError::Busy { service }
                }
                C::ServiceInCorruptedState => EventError::Corrupted { service },
                C::InsufficientPermissions => EventError::PermissionDenied { service },
                C::Interrupt => EventError::Interrupted { service },
                C::InternalFailure
                | C::UnableToCreateServiceTag
                | C::ServiceConfigCouldNotBeCreated
                | C::EventIdExceedsMaxSupportedValue
                | C::UnableToGenerateUniqueServiceId => EventError::Internal {
                    service,
                    detail: c.to_string(),
                },
            },
            EventOpenOrCreateError::SystemInFlux => EventError::Busy { service },
        }
    }

    /// A notifier of event `name` (`[a-z0-9_/-]`, e.g. `"robot/command"`), for wake-ups and
    /// lockstep: the service is `dqcell/<cell>/event/<name>`.
    ///
    /// # Errors
    /// [`EventError::InvalidName`], [`EventError::TooManyPorts`], and the others.
    pub fn notifier(&self, name: &str) -> Result<Notifier, EventError> {
        let (service, factory) = self.open_event(name)?;
        let port = factory.notifier_builder().create().map_err(|e| {
            use iceoryx2::port::notifier::NotifierCreateError as E;
            match e {
                E::ExceedsMaxSupportedNotifiers => EventError::TooManyPorts {
                    service: service.clone(),
                },
                _ => EventError::Internal {
                    service: service.clone(),
                    detail: e.to_string(),
                },
            }
        })?;
        Ok(Notifier { port, service })
    }

    /// A listener of event `name` (see [`Cell::notifier`]).
    ///
    /// # Errors
    /// As [`Cell::notifier`].
    pub fn listener(&self, name: &str) -> Result<Listener, EventError> {
        let (service, factory) = self.open_event(name)?;
        let port = factory.listener_builder().create().map_err(|e| {
            use iceoryx2::port::listener::ListenerCreateError as E;
            match e {
                E::ExceedsMaxSupportedListeners => EventError::TooManyPorts {
                    service: service.clone(),
                },
                _ => EventError::Internal {
                    service: service.clone(),
                    detail: e.to_string(),
                },
            }
        })?;
        Ok(Listener { port, service })
    }

    /// The alive nodes of this cell (this one included), for `cellctl list`.
    ///
    /// # Errors
    /// When iceoryx2's node files cannot be read.
    pub fn alive_nodes(&self) -> Result<Vec<NodeInfo>, NodeListError> {
        Self::nodes_of(&self.name, self.node.config())
    }

    /// The alive nodes of cell `cell_name`, without opening it.
    ///
    /// # Errors
    /// When iceoryx2's node files cannot be read.
    pub fn alive_nodes_of(cell_name: &str) -> Result<Vec<NodeInfo>, NodeListError> {
        Self::nodes_of(cell_name, &cell_config())
    }

    fn nodes_of(cell_name: &str, config: &Config) -> Result<Vec<NodeInfo>, NodeListError> {
        let prefix = format!("{cell_name}/");
        let mut nodes = Vec::new();
        Node::<ipc::Service>::list(config, |state| {
            if let NodeState::Alive(view) = state
                && let Some(details) = view.details()
            {
                let name = details.name().as_str();
                if let Some(process) = name.strip_prefix(&prefix) {
                    nodes.push(NodeInfo {
                        name: name.to_owned(),
                        process: Process::from_name(process),
                        pid: details.process_id().value(),
                        executable: details.executable().to_string(),
                    });
                }
            }
            iceoryx2::prelude::CallbackProgression::Continue
        })
        .map_err(list_error)?;
        nodes.sort_by(|a, b| a.name.cmp(&b.name).then(a.pid.cmp(&b.pid)));
        Ok(nodes)
    }

    /// Removes what dead nodes of cell `cell_name` (processes killed without cleaning up) left
    /// in shared memory: their ports, and the services no one else holds. The launcher calls it
    /// at start and after stopping the cell. Alive nodes and other cells are left alone. One
    /// machine-wide iceoryx2 management entry stays on purpose.
    ///
    /// # Errors
    /// An invalid cell name, or iceoryx2's node files cannot be read.
    pub fn remove_stale(cell_name: &str) -> Result<StaleCleanup, StaleCleanupError> {
        validate_cell_name(cell_name).map_err(|reason| StaleCleanupError::InvalidCellName {
            name: cell_name.to_owned(),
            reason,
        })?;
        let prefix = format!("{cell_name}/");
        Ok(remove_dead_nodes(&cell_config(), |name| {
            name.is_some_and(|n| n.starts_with(&prefix))
        })?)
    }
}

fn layout_verifier(hash: u64) -> Result<AttributeVerifier, String> {
    let key = AttributeKey::try_from(LAYOUT_KEY).map_err(|e| format!("attribute key: {e:?}"))?;
    let value = AttributeValue::try_from(format_hash(hash).as_str())
        .map_err(|e| format!("attribute value: {e:?}"))?;
    AttributeVerifier::new()
        .require(&key, &value)
        .map_err(|e| format!("attribute: {e}"))
}

/// The layout hash in a service's attributes, if there is a well-formed one.
#[must_use]
pub fn hash_attribute(attributes: &AttributeSet) -> Option<u64> {
    let key = AttributeKey::try_from(LAYOUT_KEY).ok()?;
    let value = attributes.key_value(&key, 0)?;
    parse_hash(&value.to_string())
}

/// Publishes messages of topic `T`.
#[derive(Debug)]
pub struct Publisher<T: Topic> {
    port: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    service: String,
    sequence: u64,
}

impl<T: Topic> Publisher<T> {
    /// Publishes `msg` as it is: loans a sample in shared memory, writes `msg` into it, sends
    /// it. Never waits for a subscriber: a subscriber whose queue is full loses its oldest
    /// sample.
    ///
    /// # Errors
    /// [`PublishError`]: no free sample, or a new subscriber's connection failed.
    pub fn publish(&mut self, msg: &T) -> Result<(), PublishError> {
        let sample = self.port.loan_uninit().map_err(|e| self.loan_error(e))?;
        let sample = sample.write_payload(*msg);
        sample.send().map(|_| ()).map_err(|e| match e {
            SendError::LoanError(l) => self.loan_error(l),
            SendError::ConnectionError(c) => PublishError::ConnectionFailed {
                service: self.service.clone(),
                detail: c.to_string(),
            },
            _ => PublishError::Internal {
                service: self.service.clone(),
                detail: e.to_string(),
            },
        })
    }

    /// Sets `msg`'s header (the next sequence number of this publisher, starting at 1; the
    /// timestamp now; `valid`) and publishes it. Returns the sequence number.
    ///
    /// # Errors
    /// As [`Publisher::publish`].
    pub fn publish_stamped(&mut self, msg: &mut T, valid: bool) -> Result<u64, PublishError> {
        let sequence = self.sequence + 1;
        *msg.header_mut() = crate::Header::now(sequence, valid);
        self.publish(msg)?;
        self.sequence = sequence;
        Ok(sequence)
    }

    /// Connects subscribers that joined since the last publish and hands them the history.
    /// A publisher that publishes rarely calls it once per cycle, so a late joiner gets the
    /// last value without waiting for the next message.
    ///
    /// # Errors
    /// [`PublishError::ConnectionFailed`].
    pub fn update_connections(&self) -> Result<(), PublishError> {
        self.port
            .update_connections()
            .map_err(|e: ConnectionFailure| PublishError::ConnectionFailed {
                service: self.service.clone(),
                detail: e.to_string(),
            })
    }

    /// The service name.
    #[must_use]
    pub fn service(&self) -> &str {
        &self.service
    }

    fn loan_error(&self, e: LoanError) -> PublishError {
        match e {
            LoanError::OutOfMemory | LoanError::ExceedsMaxLoans => PublishError::OutOfSamples {
                service: self.service.clone(),
            },
            _ => PublishError::Internal {
                service: self.service.clone(),
                detail: e.to_string(),
            },
        }
    }
}

/// Receives messages of topic `T`.
#[derive(Debug)]
pub struct Subscriber<T: Topic> {
    port: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    service: String,
    _topic: PhantomData<T>,
}

impl<T: Topic> Subscriber<T> {
    fn receive(&self) -> Result<Option<T>, ReceiveError> {
        match self.port.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(iceoryx2::port::ReceiveError::ExceedsMaxBorrows) => {
                Err(ReceiveError::TooManyBorrowed {
                    service: self.service.clone(),
                })
            }
            Err(iceoryx2::port::ReceiveError::ConnectionFailure(c)) => {
                Err(ReceiveError::ConnectionFailed {
                    service: self.service.clone(),
                    detail: c.to_string(),
                })
            }
        }
    }

    /// Takes every pending sample and returns the newest, `None` if there was none. A reader
    /// that calls it once per cycle always sees the newest value and never lags behind.
    ///
    /// With several publishers (heartbeat, goal) "newest" is the last one received, in no
    /// defined order between publishers: use [`Subscriber::for_each`] there.
    ///
    /// # Errors
    /// [`ReceiveError`] when a publisher's memory cannot be mapped.
    pub fn latest(&mut self) -> Result<Option<T>, ReceiveError> {
        let mut newest = None;
        while let Some(msg) = self.receive()? {
            newest = Some(msg);
        }
        Ok(newest)
    }

    /// Calls `f` on every pending sample, oldest first (per publisher). Returns how many.
    ///
    /// # Errors
    /// As [`Subscriber::latest`]; the samples before the failure were handed to `f`.
    pub fn for_each(&mut self, mut f: impl FnMut(&T)) -> Result<usize, ReceiveError> {
        let mut count = 0;
        while let Some(msg) = self.receive()? {
            f(&msg);
            count += 1;
        }
        Ok(count)
    }

    /// True iff a sample is pending.
    ///
    /// # Errors
    /// As [`Subscriber::latest`].
    pub fn has_samples(&self) -> Result<bool, ReceiveError> {
        self.port
            .has_samples()
            .map_err(|c| ReceiveError::ConnectionFailed {
                service: self.service.clone(),
                detail: c.to_string(),
            })
    }

    /// The service name.
    #[must_use]
    pub fn service(&self) -> &str {
        &self.service
    }
}

/// Wakes the listeners of one event.
#[derive(Debug)]
pub struct Notifier {
    port: iceoryx2::port::notifier::Notifier<ipc::Service>,
    service: String,
}

impl Notifier {
    /// Wakes every listener of the event. Returns how many were notified.
    ///
    /// # Errors
    /// [`EventError::Internal`].
    pub fn notify(&self) -> Result<usize, EventError> {
        self.port.notify().map_err(|e| EventError::Internal {
            service: self.service.clone(),
            detail: e.to_string(),
        })
    }

    /// The service name.
    #[must_use]
    pub fn service(&self) -> &str {
        &self.service
    }
}

/// Waits for the notifiers of one event.
#[derive(Debug)]
pub struct Listener {
    port: iceoryx2::port::listener::Listener<ipc::Service>,
    service: String,
}

impl Listener {
    fn wait_error(&self, e: ListenerWaitError) -> EventError {
        match e {
            ListenerWaitError::InterruptSignal => EventError::Interrupted {
                service: self.service.clone(),
            },
            _ => EventError::Internal {
                service: self.service.clone(),
                detail: e.to_string(),
            },
        }
    }

    /// Blocks until notified or until `timeout` has passed. Returns true iff notified; all
    /// notifications pending are consumed (several notifies before a wait wake it once).
    ///
    /// # Errors
    /// [`EventError::Interrupted`] on a signal, [`EventError::Internal`].
    pub fn wait(&self, timeout: Duration) -> Result<bool, EventError> {
        self.port
            .timed_wait(|_| {}, timeout)
            .map(|n| n > 0)
            .map_err(|e| self.wait_error(e))
    }

    /// Like [`Listener::wait`] without blocking.
    ///
    /// # Errors
    /// As [`Listener::wait`].
    pub fn try_wait(&self) -> Result<bool, EventError> {
        self.port
            .try_wait(|_| {})
            .map(|n| n > 0)
            .map_err(|e| self.wait_error(e))
    }

    /// The service name.
    #[must_use]
    pub fn service(&self) -> &str {
        &self.service
    }
}
