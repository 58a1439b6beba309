//! The wgpu context: instance, adapter, device and queue, created once and shared by every
//! kernel and evaluation.

use super::error::GpuError;
use std::sync::{Arc, Mutex};

/// Environment variable that restricts adapter choice to names containing its value
/// (case-insensitive), e.g. `QUADTUNE_ADAPTER=nvidia`.
pub const ADAPTER_ENV: &str = "QUADTUNE_ADAPTER";

/// What an adapter is, in words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    /// A software rasteriser (lavapipe / llvmpipe, SwiftShader, WARP, ...).
    pub software: bool,
}

impl AdapterSummary {
    pub fn of(info: &wgpu::AdapterInfo) -> Self {
        AdapterSummary {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver: format!("{} {}", info.driver, info.driver_info)
                .trim()
                .to_string(),
            software: is_software(info),
        }
    }
}

impl std::fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}, {}{}{})",
            self.name,
            self.backend,
            self.device_type,
            if self.software { ", software" } else { "" },
            if self.driver.is_empty() {
                String::new()
            } else {
                format!(", {}", self.driver)
            }
        )
    }
}

/// Whether an adapter is a software implementation running on the CPU.
pub fn is_software(info: &wgpu::AdapterInfo) -> bool {
    let name = info.name.to_lowercase();
    info.device_type == wgpu::DeviceType::Cpu
        || [
            "llvmpipe",
            "lavapipe",
            "softpipe",
            "swiftshader",
            "basic render",
        ]
        .iter()
        .any(|s| name.contains(s))
}

/// Which adapters may be chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdapterPolicy {
    /// Hardware GPUs only (what `--backend auto` takes; a software adapter runs on the CPU's
    /// own cores, see `evaluator::auto_context`).
    HardwareOnly,
    /// Any adapter, software ones included (`--backend gpu`, the CI's lavapipe).
    Any,
}

/// Why no context could be built.
#[derive(Debug, thiserror::Error)]
pub enum ContextError {
    #[error("no usable adapter: {}", describe_found(.found, .policy, .filter.as_deref()))]
    NoAdapter {
        found: Vec<AdapterSummary>,
        policy: AdapterPolicy,
        filter: Option<String>,
    },
    #[error("cannot open a device on {adapter}: {message}")]
    Device {
        adapter: Box<AdapterSummary>,
        message: String,
    },
}

fn describe_found(
    found: &[AdapterSummary],
    policy: &AdapterPolicy,
    filter: Option<&str>,
) -> String {
    let mut s = if found.is_empty() {
        "wgpu found no adapter at all (Vulkan / Metal / DX12; on Linux install a Vulkan \
         driver, e.g. mesa-vulkan-drivers for lavapipe)"
            .to_string()
    } else {
        let list: Vec<String> = found.iter().map(|a| a.to_string()).collect();
        format!("wgpu found {}: {}", found.len(), list.join("; "))
    };
    if *policy == AdapterPolicy::HardwareOnly && found.iter().any(|a| a.software) {
        s += " (software adapters are skipped here: they share the CPU's cores, and their f32 \
              rounds unlike the CPU lanes', whose results are the same on every CPU)";
    }
    if let Some(f) = filter {
        s += &format!(" ({ADAPTER_ENV}={f:?} filters them by name)");
    }
    s
}

/// The instance used everywhere: Vulkan, Metal and DX12 (the backends with reliable compute);
/// `WGPU_BACKEND` overrides it.
pub fn new_instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::PRIMARY;
    desc = desc.with_env();
    wgpu::Instance::new(desc)
}

/// Every adapter wgpu sees.
pub fn enumerate_adapters(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
}

/// Summaries of every adapter (for `info` and error messages).
pub fn list_adapters() -> Vec<AdapterSummary> {
    let instance = new_instance();
    enumerate_adapters(&instance)
        .iter()
        .map(|a| AdapterSummary::of(&a.get_info()))
        .collect()
}

pub(crate) fn rank(info: &wgpu::AdapterInfo) -> u32 {
    if is_software(info) {
        return 10;
    }
    let t = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 10,
    };
    // Prefer Vulkan / Metal / DX12 over GL for the same kind of device.
    t * 2
        + match info.backend {
            wgpu::Backend::Gl => 1,
            _ => 0,
        }
}

/// One adapter, its device and queue, and the device-lost / uncaptured-error flags.
pub struct GpuContext {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub summary: AdapterSummary,
    /// The device's limits (the adapter's, requested in full).
    pub limits: wgpu::Limits,
    lost: Arc<Mutex<Option<String>>>,
    uncaptured: Arc<Mutex<Vec<String>>>,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.summary)
            .finish()
    }
}

impl GpuContext {
    /// Picks the best adapter the policy allows (discrete > integrated > virtual > other >
    /// software; `QUADTUNE_ADAPTER` filters by name) and opens a device on it.
    pub fn new(policy: AdapterPolicy) -> Result<Self, ContextError> {
        let instance = new_instance();
        let adapters = enumerate_adapters(&instance);
        let found: Vec<AdapterSummary> = adapters
            .iter()
            .map(|a| AdapterSummary::of(&a.get_info()))
            .collect();
        let filter = std::env::var(ADAPTER_ENV).ok().filter(|s| !s.is_empty());
        let best = adapters
            .into_iter()
            .filter(|a| {
                let info = a.get_info();
                let name_ok = filter
                    .as_ref()
                    .is_none_or(|f| info.name.to_lowercase().contains(&f.to_lowercase()));
                let kind_ok = policy == AdapterPolicy::Any || !is_software(&info);
                name_ok && kind_ok
            })
            .min_by_key(|a| rank(&a.get_info()));
        let Some(adapter) = best else {
            return Err(ContextError::NoAdapter {
                found,
                policy,
                filter,
            });
        };
        Self::open(instance, adapter)
    }

    /// Opens a device and queue on `adapter` (one of `instance`'s), requesting the adapter's
    /// limits in full. Each call gives a context of its own, with its own device and queue.
    pub fn open(instance: wgpu::Instance, adapter: wgpu::Adapter) -> Result<Self, ContextError> {
        let info = adapter.get_info();
        let summary = AdapterSummary::of(&info);
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("quadtune"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| ContextError::Device {
            adapter: Box::new(summary.clone()),
            message: e.to_string(),
        })?;
        let lost = Arc::new(Mutex::new(None));
        let lost_cb = lost.clone();
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut l) = lost_cb.lock() {
                *l = Some(format!("{reason:?}: {message}"));
            }
        });
        let uncaptured = Arc::new(Mutex::new(Vec::new()));
        let unc_cb = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut u) = unc_cb.lock() {
                u.push(e.to_string());
            }
        }));
        let limits = device.limits();
        Ok(GpuContext {
            instance,
            adapter,
            device,
            queue,
            info,
            summary,
            limits,
            lost,
            uncaptured,
        })
    }

    /// An error if the device was lost ([`GpuError::DeviceLost`]) or reported errors nobody
    /// captured ([`GpuError::Uncaptured`], which clears them).
    pub fn check_health(&self) -> Result<(), GpuError> {
        if let Some(message) = self.lost.lock().ok().and_then(|l| l.clone()) {
            return Err(GpuError::DeviceLost {
                adapter: self.summary.name.clone(),
                message,
            });
        }
        if let Ok(mut u) = self.uncaptured.lock() {
            if !u.is_empty() {
                return Err(GpuError::Uncaptured {
                    adapter: self.summary.name.clone(),
                    errors: std::mem::take(&mut *u),
                });
            }
        }
        Ok(())
    }

    /// Marks the device lost (tests of the error path).
    #[cfg(feature = "testing")]
    pub fn simulate_loss(&self, message: &str) {
        if let Ok(mut l) = self.lost.lock() {
            *l = Some(format!("simulated: {message}"));
        }
    }
}
