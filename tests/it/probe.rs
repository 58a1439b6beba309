//! What the tests that call the shader's functions on the device share: a debug entry point
//! appended to the evaluation shader, and reading its results back.

use quadtune::gpu::kernel::EVALUATE_WGSL;
use quadtune::gpu::GpuContext;

/// The pipeline of `entry`, an entry point of `extra` appended to the evaluation shader;
/// panics when the probe kernel does not compile.
pub fn probe_pipeline(
    device: &wgpu::Device,
    label: &str,
    extra: &str,
    entry: &str,
) -> wgpu::ComputePipeline {
    let source = format!("{EVALUATE_WGSL}\n{extra}");
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(label),
        layout: None,
        module: &module,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    });
    assert!(
        pollster::block_on(scope.pop()).is_none(),
        "{label}: probe kernel does not compile"
    );
    pipeline
}

/// Submits `enc` with a copy of the first `bytes` of `src` to a staging buffer, waits, and
/// returns them as `T`s.
pub fn read_back<T: bytemuck::Pod>(
    ctx: &GpuContext,
    mut enc: wgpu::CommandEncoder,
    src: &wgpu::Buffer,
    bytes: u64,
) -> Vec<T> {
    let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("probe staging"),
        size: bytes,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    enc.copy_buffer_to_buffer(src, 0, &staging, 0, bytes);
    ctx.queue.submit([enc.finish()]);
    let slice = staging.slice(..);
    slice.map_async(wgpu::MapMode::Read, |r| r.expect("map"));
    ctx.device
        .poll(wgpu::PollType::wait_indefinitely())
        .expect("poll");
    let words = bytemuck::cast_slice(&slice.get_mapped_range().expect("range")).to_vec();
    words
}
