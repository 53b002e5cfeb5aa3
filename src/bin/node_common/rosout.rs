//! Logging: every record that passes the `RUST_LOG` / `--log-level` filter goes to stderr
//! (env_logger) and, once the node exists, to `/rosout` (`rcl_interfaces/msg/Log`, stamped with
//! the wall clock, named like rclcpp's loggers: `ns.node`). Records of the DDS stack itself stay
//! on stderr only (publishing them could recurse).

use std::cell::Cell;
use std::sync::OnceLock;

use ros2_client::log::LogLevel;
use ros2_client::{NodeLoggingHandle, RosoutRaw};

struct Logger {
    inner: env_logger::Logger,
    name: String,
    rosout: OnceLock<NodeLoggingHandle>,
}

static LOGGER: OnceLock<Logger> = OnceLock::new();

thread_local! {
    static IN_ROSOUT: Cell<bool> = const { Cell::new(false) };
}

/// Installs the logger with an env_logger `filter`; `name` is the ROS logger name.
pub fn init(filter: &str, name: String) {
    let inner = env_logger::Builder::new()
        .parse_filters(filter)
        .format_timestamp_millis()
        .build();
    let max = inner.filter();
    let l = LOGGER.get_or_init(|| Logger {
        inner,
        name,
        rosout: OnceLock::new(),
    });
    if log::set_logger(l).is_ok() {
        log::set_max_level(max);
    }
}

/// From now on records are also published on `/rosout`.
pub fn attach(handle: NodeLoggingHandle) {
    if let Some(l) = LOGGER.get() {
        let _ = l.rosout.set(handle);
    }
}

fn level(l: log::Level) -> LogLevel {
    match l {
        log::Level::Error => LogLevel::Error,
        log::Level::Warn => LogLevel::Warn,
        log::Level::Info => LogLevel::Info,
        log::Level::Debug | log::Level::Trace => LogLevel::Debug,
    }
}

impl log::Log for Logger {
    fn enabled(&self, m: &log::Metadata) -> bool {
        self.inner.enabled(m)
    }

    fn log(&self, r: &log::Record) {
        if !self.inner.matches(r) {
            return;
        }
        self.inner.log(r);
        let t = r.target();
        if t.starts_with("rustdds") || t.starts_with("ros2_client") || t.starts_with("mio") {
            return;
        }
        let Some(h) = self.rosout.get() else { return };
        if IN_ROSOUT.with(|c| c.replace(true)) {
            return;
        }
        h.rosout_raw(
            ros2_client::builtin_interfaces::Time::now(),
            level(r.level()),
            &self.name,
            &r.args().to_string(),
            r.file().unwrap_or(""),
            r.module_path().unwrap_or(""),
            r.line().unwrap_or(0),
        );
        IN_ROSOUT.with(|c| c.set(false));
    }

    fn flush(&self) {
        self.inner.flush();
    }
}
