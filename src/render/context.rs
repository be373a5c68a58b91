//! The GPU context: instance, adapter, device and queue, created once per
//! process, headless (no window, no display, no surface).

use std::sync::{Arc, Mutex};

use crate::error::{Error, Result};

/// Environment variable that forces a backend: vulkan, gl, metal or dx12.
pub const BACKEND_ENV: &str = "STEREOSERVO_BACKEND";

/// Device, queue and what was picked.
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: wgpu::Adapter,
    pub info: wgpu::AdapterInfo,
    /// The first error wgpu reported outside a call (validation, out of
    /// memory, device lost), kept until [`GpuContext::take_error`]: wgpu's
    /// default would panic.
    errors: Arc<Mutex<Option<String>>>,
}

impl GpuContext {
    /// Picks an adapter: a hardware one if there is one (discrete, then
    /// integrated, then virtual), else whatever is there — on a machine
    /// without a GPU, Mesa's llvmpipe through the GL backend (EGL) or
    /// lavapipe through Vulkan. `STEREOSERVO_BACKEND` restricts the search.
    pub fn new() -> Result<Self> {
        let backends = backends_from_env()?;
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = backends;
        let instance = wgpu::Instance::new(desc);
        let mut adapters = pollster::block_on(instance.enumerate_adapters(backends));
        adapters.sort_by_key(|a| preference(a.get_info().device_type));
        let tried = backend_names(backends);
        let adapter = adapters.into_iter().next().ok_or_else(|| {
            Error::Gpu(format!(
                "no GPU adapter found (backends tried: {tried}). Install a GPU driver, or Mesa's software \
                 rasterizers: llvmpipe for GL/EGL (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri) or lavapipe \
                 for Vulkan (Debian: mesa-vulkan-drivers); {BACKEND_ENV}=gl|vulkan|metal|dx12 forces a backend"
            ))
        })?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("stereoservo"),
            required_features: wgpu::Features::empty(),
            // The adapter's own limits: texture sizes are checked against
            // them when a renderer is built, with a clear error.
            required_limits: adapter.limits(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| Error::Gpu(format!("adapter `{}` refused a device: {e}", info.name)))?;
        let errors = Arc::new(Mutex::new(None));
        let slot = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let mut slot = slot.lock().unwrap_or_else(|p| p.into_inner());
            slot.get_or_insert_with(|| e.to_string());
        }));
        let slot = errors.clone();
        device.set_device_lost_callback(move |reason, message| {
            let mut slot = slot.lock().unwrap_or_else(|p| p.into_inner());
            slot.get_or_insert_with(|| match message.trim() {
                "" => format!("device lost ({reason:?})"),
                m => format!("device lost ({reason:?}): {m}"),
            });
        });
        Ok(Self {
            device,
            queue,
            adapter,
            info,
            errors,
        })
    }

    /// The error wgpu reported since the last call, as an [`Error::Gpu`].
    pub fn take_error(&self) -> Result<()> {
        match self.errors.lock().unwrap_or_else(|p| p.into_inner()).take() {
            Some(e) => Err(Error::Gpu(format!("GPU error on `{}`: {e}", self.info.name))),
            None => Ok(()),
        }
    }

    /// Blocks until `submission` (or, with `None`, everything submitted)
    /// has run. A fault wgpu reported (a lost device) is the error, before
    /// what the wait itself says of it (a submission that never happened).
    pub fn wait(&self, submission: Option<wgpu::SubmissionIndex>) -> Result<()> {
        let waited = self.device.poll(wgpu::PollType::Wait {
            submission_index: submission,
            timeout: None,
        });
        if waited.is_err() {
            // A wait that fails returns before wgpu runs its callbacks (a
            // lost device's submissions are never "successful", so waiting
            // for one fails first): waiting for what did run lets the
            // device-lost callback say what happened.
            let _ = self.device.poll(wgpu::PollType::wait_indefinitely());
        }
        self.take_error()?;
        waited
            .map(drop)
            .map_err(|e| Error::Gpu(format!("waiting for `{}`: {e}", self.info.name)))
    }

    /// Asks for the first `size` bytes of `buffer` mapped for reading once
    /// `submission` (which writes them) has run, without waiting.
    pub fn map_after(&self, buffer: &wgpu::Buffer, size: u64, submission: wgpu::SubmissionIndex) -> PendingMap {
        let (tx, rx) = std::sync::mpsc::channel();
        buffer.slice(..size).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        PendingMap {
            buffer: buffer.clone(),
            size,
            submission,
            mapped: rx,
        }
    }
}

fn preference(t: wgpu::DeviceType) -> u8 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

fn backends_from_env() -> Result<wgpu::Backends> {
    match std::env::var(BACKEND_ENV) {
        Err(_) => Ok(wgpu::Backends::all()),
        Ok(v) => match v.to_ascii_lowercase().as_str() {
            "vulkan" => Ok(wgpu::Backends::VULKAN),
            "gl" | "gles" | "opengl" => Ok(wgpu::Backends::GL),
            "metal" => Ok(wgpu::Backends::METAL),
            "dx12" => Ok(wgpu::Backends::DX12),
            _ => Err(Error::Unsupported(format!(
                "{BACKEND_ENV}={v:?}: expected one of vulkan, gl, metal, dx12"
            ))),
        },
    }
}

fn backend_names(b: wgpu::Backends) -> String {
    let names: Vec<&str> = [
        (wgpu::Backends::VULKAN, "Vulkan"),
        (wgpu::Backends::GL, "GL"),
        (wgpu::Backends::METAL, "Metal"),
        (wgpu::Backends::DX12, "DX12"),
    ]
    .iter()
    .filter(|(flag, _)| b.contains(*flag))
    .map(|(_, n)| *n)
    .collect();
    names.join(", ")
}

/// A readback in flight: a buffer asked mapped once the submission that
/// fills it has run ([`GpuContext::map_after`]). The one mechanism behind
/// the image and the moments readbacks.
pub struct PendingMap {
    buffer: wgpu::Buffer,
    size: u64,
    submission: wgpu::SubmissionIndex,
    mapped: std::sync::mpsc::Receiver<std::result::Result<(), wgpu::BufferAsyncError>>,
}

impl PendingMap {
    /// Waits for that submission only (not for anything submitted after
    /// it), hands `read` the mapped bytes and unmaps them.
    pub fn read<R>(self, ctx: &GpuContext, read: impl FnOnce(&[u8]) -> R) -> Result<R> {
        ctx.wait(Some(self.submission))?;
        self.mapped
            .recv()
            .map_err(|_| Error::Gpu("a readback never completed".into()))?
            .map_err(|e| Error::Gpu(format!("mapping a readback buffer: {e}")))?;
        let out = {
            let data = self
                .buffer
                .get_mapped_range(..self.size)
                .map_err(|e| Error::Gpu(format!("reading a readback buffer: {e}")))?;
            read(&data)
        };
        self.buffer.unmap();
        Ok(out)
    }
}
