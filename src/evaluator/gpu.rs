//! The GPU evaluator: the kernel of `shaders/*.wgsl` on a wgpu device, f32, one invocation per
//! (genome, scenario instance) pair in one grid (x: genomes, y: instances, so a workgroup
//! flies one instance), long runs split over several dispatches. The step-response
//! accumulators (shaders/response.wgsl) persist in their own buffer between dispatches and
//! come back with the costs, unless `Physics::response_off` compiles them out. A batch with
//! loop gains or delays (`Instance::perturbs_loops`) also gets each pair's delay ring (sized
//! to the batch's longest delay) and its error envelope (shaders/envelope.wgsl); other
//! batches compile both out and bind placeholder buffers.

use super::{check_f32_steps, check_inputs, EvalError, Evaluator, Genome};
use crate::field::FieldError;
use crate::gpu::error::{GpuError, WgpuError};
use crate::gpu::kernel::{
    loop_iterations_per_dispatch, EvaluateKernel, Variant, DEFAULT_SAMPLES_PER_DISPATCH,
    LAVAPIPE_LOOP_LIMIT, MAX_SAMPLES_PER_DISPATCH,
};
use crate::gpu::layout::{
    response_measure, EnvelopeState, InstanceEntry, Output, Params, ResponseState, State,
    DERIVATIVE_ERROR_DIFFERENCE, DERIVATIVE_MEASURED_RATE, FEEDFORWARD_OFF, FEEDFORWARD_ON, F_GUST,
    F_MOTOR_LAG, F_NOISE, F_ROTORS, F_TURBULENCE, GENOME_FLOATS, MIXING_EXACT_INVERSE,
    MIXING_PAPER_EQ15, OUTER_THRUST_HOVER, OUTER_THRUST_LIVE, OUT_MAGIC, RATES_BODY_STATES,
    RATES_KINEMATIC, WORKGROUP_SIZE,
};
use crate::gpu::{AdapterPolicy, GpuContext};
use crate::instances::Instance;
use crate::model::scenario::Scenario;
use crate::model::N_STATES;
use crate::num::philox::key_of;
use crate::sim::envelope::EnvelopeWindows;
use crate::sim::physics::{
    ControlUpdate, Derivative, OuterMixing, OuterThrust, Physics, RateSource,
};
use crate::sim::response::ResponseLevels;
use crate::sim::tracking_errors;
use crate::sim::{RunCosts, RunSetup};
use bytemuck::Zeroable;
use std::mem::size_of;
use std::sync::Arc;

/// Tuning knobs of the GPU evaluator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GpuOptions {
    /// Samples each dispatch advances every instance by (at most
    /// [`MAX_SAMPLES_PER_DISPATCH`], far below lavapipe's 65,535 loop iterations).
    pub samples_per_dispatch: u32,
    /// Genomes per chunk (0: as many as the device's limits allow).
    pub max_genomes_per_chunk: usize,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions {
            samples_per_dispatch: DEFAULT_SAMPLES_PER_DISPATCH,
            max_genomes_per_chunk: 0,
        }
    }
}

#[cfg(feature = "testing")]
pub use hooks::GpuTestHooks;
#[cfg(not(feature = "testing"))]
use hooks::GpuTestHooks;

mod hooks {
    /// Faults and coverage the integration tests force on the GPU evaluator (the `testing`
    /// feature's `GpuEvaluator::set_test_hooks`); all off otherwise.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
    pub struct GpuTestHooks {
        /// Accept samples_per_dispatch above the safe maximum (shows that the step check
        /// catches a run cut short).
        pub unchecked_split: bool,
        /// Run at most this many of the dispatches a run needs (`Some(0)` leaves the outputs
        /// poisoned).
        pub debug_max_dispatches: Option<u32>,
        /// Compile every path in (disturbances, control period, each reference kind) whatever
        /// the instances take: one program for sets that would get different variants, so
        /// their bits compare.
        pub all_paths: bool,
    }
}

/// Environment variable overriding [`GpuOptions::samples_per_dispatch`].
pub const SAMPLES_PER_DISPATCH_ENV: &str = "QUADTUNE_SAMPLES_PER_DISPATCH";
/// Environment variable overriding [`GpuOptions::max_genomes_per_chunk`].
pub const GENOMES_PER_CHUNK_ENV: &str = "QUADTUNE_GENOMES_PER_CHUNK";

impl GpuOptions {
    /// The defaults, with `QUADTUNE_SAMPLES_PER_DISPATCH` and `QUADTUNE_GENOMES_PER_CHUNK`
    /// applied when set (the range is checked when the options reach an evaluator).
    pub fn from_env() -> Result<Self, EvalError> {
        let mut o = GpuOptions::default();
        let read = |k: &str| -> Result<Option<u64>, EvalError> {
            match std::env::var(k) {
                Ok(v) => v.trim().parse().map(Some).map_err(|_| {
                    EvalError::Option(FieldError(format!(
                        "{k} = {v:?} is not a non-negative integer"
                    )))
                }),
                Err(_) => Ok(None),
            }
        };
        if let Some(v) = read(SAMPLES_PER_DISPATCH_ENV)? {
            if v == 0 || v > MAX_SAMPLES_PER_DISPATCH as u64 {
                return Err(EvalError::Option(FieldError(format!(
                    "{SAMPLES_PER_DISPATCH_ENV} = {v} is outside 1..={MAX_SAMPLES_PER_DISPATCH} \
                     (lavapipe silently stops shader loops after {LAVAPIPE_LOOP_LIMIT} \
                     iterations)"
                ))));
            }
            o.samples_per_dispatch = v as u32;
        }
        if let Some(v) = read(GENOMES_PER_CHUNK_ENV)? {
            o.max_genomes_per_chunk = v as usize;
        }
        Ok(o)
    }
}

/// What the last evaluation did on the device.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GpuRunStats {
    pub chunks: usize,
    pub genomes_per_chunk: usize,
    pub dispatches_per_chunk: u32,
    pub samples_per_dispatch: u32,
}

/// Buffers for one (genomes per chunk, instance count, delay ring length, envelope),
/// reused across evaluations.
struct Buffers {
    genomes_per_chunk: usize,
    n_instances: usize,
    /// Ring slots per pair the ring buffer holds (0: a placeholder).
    ring_len: u32,
    /// Whether the envelope buffer holds every pair (else a placeholder).
    envelope: bool,
    params: wgpu::Buffer,
    genomes: wgpu::Buffer,
    instances: wgpu::Buffer,
    states: wgpu::Buffer,
    outputs: wgpu::Buffer,
    responses: wgpu::Buffer,
    rings: wgpu::Buffer,
    envelopes: wgpu::Buffer,
    /// The outputs, then the responses, then the envelopes.
    staging: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    poison: Vec<Output>,
}

/// Scores populations on a GPU adapter.
pub struct GpuEvaluator {
    ctx: Arc<GpuContext>,
    kernel: EvaluateKernel,
    options: GpuOptions,
    hooks: GpuTestHooks,
    buffers: Option<Buffers>,
    stats: GpuRunStats,
    #[cfg(feature = "testing")]
    buffer_builds: usize,
    /// Set while the staging buffer may be mapped (between map_async and unmap).
    readback_open: bool,
}

impl GpuEvaluator {
    /// On the best adapter the policy allows.
    pub fn with_policy(policy: AdapterPolicy, options: GpuOptions) -> Result<Self, EvalError> {
        let ctx = GpuContext::new(policy).map_err(GpuError::from)?;
        Self::new(Arc::new(ctx), options)
    }

    /// On an existing context (compiles the shader module and the nominal pipeline once; the
    /// other variants when a batch first needs them).
    pub fn new(ctx: Arc<GpuContext>, options: GpuOptions) -> Result<Self, EvalError> {
        let kernel = EvaluateKernel::new(&ctx)?;
        let mut ev = GpuEvaluator {
            ctx,
            kernel,
            options: GpuOptions::default(),
            hooks: GpuTestHooks::default(),
            buffers: None,
            stats: GpuRunStats::default(),
            #[cfg(feature = "testing")]
            buffer_builds: 0,
            readback_open: false,
        };
        ev.set_options(options)?;
        Ok(ev)
    }

    /// Changes the options (checked: samples_per_dispatch in 1..=MAX_SAMPLES_PER_DISPATCH).
    pub fn set_options(&mut self, options: GpuOptions) -> Result<(), EvalError> {
        let s = options.samples_per_dispatch;
        if s == 0 || (s > MAX_SAMPLES_PER_DISPATCH && !self.hooks.unchecked_split) {
            return Err(EvalError::Option(FieldError(format!(
                "samples_per_dispatch = {s} is outside 1..={MAX_SAMPLES_PER_DISPATCH}: a \
                 dispatch runs {} loop iterations per invocation and lavapipe silently stops \
                 shader loops after {LAVAPIPE_LOOP_LIMIT}",
                loop_iterations_per_dispatch(s)
            ))));
        }
        if options.max_genomes_per_chunk != self.options.max_genomes_per_chunk {
            self.buffers = None;
        }
        self.options = options;
        Ok(())
    }

    /// Sets the test hooks; they apply from the next [`GpuEvaluator::set_options`] (the
    /// split check) and the next batch.
    #[cfg(feature = "testing")]
    pub fn set_test_hooks(&mut self, hooks: GpuTestHooks) {
        self.hooks = hooks;
    }

    pub fn options(&self) -> GpuOptions {
        self.options
    }

    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// What the last evaluation did.
    pub fn stats(&self) -> GpuRunStats {
        self.stats
    }

    /// How many times the buffers were (re)built (once per population size).
    #[cfg(feature = "testing")]
    pub fn buffer_builds(&self) -> usize {
        self.buffer_builds
    }

    /// The most genomes one chunk can hold under the device's limits (on `n_instances`
    /// instances each, none delayed).
    pub fn max_genomes_per_chunk(&self, n_instances: usize) -> usize {
        self.chunk_cap(n_instances, 0, false)
    }

    /// [`GpuEvaluator::max_genomes_per_chunk`] with `ring_len` ring slots per pair and,
    /// with `envelope`, the envelopes.
    fn chunk_cap(&self, n_instances: usize, ring_len: u32, envelope: bool) -> usize {
        let l = &self.ctx.limits;
        let binding = l.max_storage_buffer_binding_size;
        let max_buf = l.max_buffer_size;
        let per_buffer =
            |bytes_per_genome: u64| (binding.min(max_buf) / bytes_per_genome.max(1)) as usize;
        let ns = n_instances as u64;
        let env_bytes = if envelope {
            size_of::<EnvelopeState>() as u64
        } else {
            0
        };
        let by_state = per_buffer(size_of::<State>() as u64 * ns);
        let by_output = per_buffer(size_of::<Output>() as u64 * ns);
        let by_response = per_buffer(size_of::<ResponseState>() as u64 * ns);
        let by_ring = per_buffer(4 * ring_len as u64 * ns);
        let by_envelope = per_buffer(env_bytes * ns);
        // The staging buffer holds the outputs, the responses and the envelopes.
        let by_staging = (max_buf
            / ((size_of::<Output>() + size_of::<ResponseState>()) as u64 + env_bytes)
            / ns.max(1)) as usize;
        let by_genome = per_buffer((GENOME_FLOATS * 4) as u64);
        // Genomes run along the grid's x.
        let by_groups =
            (l.max_compute_workgroups_per_dimension as u64 * WORKGROUP_SIZE as u64) as usize;
        let mut cap = by_state
            .min(by_output)
            .min(by_response)
            .min(by_ring)
            .min(by_envelope)
            .min(by_staging)
            .min(by_genome)
            .min(by_groups)
            .max(1);
        if self.options.max_genomes_per_chunk > 0 {
            cap = cap.min(self.options.max_genomes_per_chunk);
        }
        cap
    }

    /// Makes sure the buffers hold at least `genomes` genomes on `n_instances` instances.
    /// Buffers are reused whenever they are large enough (a GA's batch shrinks by the elites
    /// and duplicates it does not re-score, so it varies by a few genomes every generation);
    /// when they must grow, they grow to cover the previous size as well, up to `cap`.
    /// The ring buffer holds `ring_len` slots per pair (0: no delay), the envelope buffer
    /// every pair's envelope when `envelope`.
    fn ensure_buffers(
        &mut self,
        genomes: usize,
        n_instances: usize,
        (ring_len, envelope): (u32, bool),
        cap: usize,
    ) {
        let mut genomes_per_chunk = genomes;
        if let Some(b) = &self.buffers {
            // Pairs are stored instance-major with the chunk's genome count as stride: a
            // chunk that fits in both counts fits in the buffers.
            if b.genomes_per_chunk >= genomes_per_chunk
                && b.n_instances >= n_instances
                && b.ring_len >= ring_len
                && (b.envelope || !envelope)
            {
                return;
            }
            if b.n_instances == n_instances {
                genomes_per_chunk = genomes_per_chunk.max(b.genomes_per_chunk).min(cap);
            }
        }
        let device = &self.ctx.device;
        let n_inst = (genomes_per_chunk * n_instances) as u64;
        let buf = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage,
                mapped_at_creation: false,
            })
        };
        use wgpu::BufferUsages as U;
        let params = buf(
            "params",
            size_of::<Params>() as u64,
            U::UNIFORM | U::COPY_DST,
        );
        let genomes = buf(
            "genomes",
            (genomes_per_chunk * GENOME_FLOATS * 4) as u64,
            U::STORAGE | U::COPY_DST,
        );
        let instances = buf(
            "instances",
            (n_instances * size_of::<InstanceEntry>()) as u64,
            U::STORAGE | U::COPY_DST,
        );
        let states = buf(
            "states",
            n_inst * size_of::<State>() as u64,
            U::STORAGE | U::COPY_DST,
        );
        let out_bytes = n_inst * size_of::<Output>() as u64;
        let outputs = buf("outputs", out_bytes, U::STORAGE | U::COPY_DST | U::COPY_SRC);
        let resp_bytes = n_inst * size_of::<ResponseState>() as u64;
        let responses = buf("responses", resp_bytes, U::STORAGE | U::COPY_SRC);
        // Placeholders (never read) when no instance needs them.
        let rings = buf(
            "rings",
            (n_inst * ring_len as u64 * 4).max(4),
            U::STORAGE | U::COPY_DST,
        );
        let env_bytes = if envelope {
            n_inst * size_of::<EnvelopeState>() as u64
        } else {
            0
        };
        let envelopes = buf(
            "envelopes",
            env_bytes.max(size_of::<EnvelopeState>() as u64),
            U::STORAGE | U::COPY_SRC,
        );
        let staging = buf(
            "staging",
            out_bytes + resp_bytes + env_bytes,
            U::MAP_READ | U::COPY_DST,
        );
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("evaluate"),
            layout: &self.kernel.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: genomes.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: instances.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: states.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: outputs.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: responses.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 6,
                    resource: rings.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 7,
                    resource: envelopes.as_entire_binding(),
                },
            ],
        });
        self.buffers = Some(Buffers {
            genomes_per_chunk,
            n_instances,
            ring_len,
            envelope,
            params,
            genomes,
            instances,
            states,
            outputs,
            responses,
            rings,
            envelopes,
            staging,
            bind_group,
            poison: vec![Output::poison(); n_inst as usize],
        });
        #[cfg(feature = "testing")]
        {
            self.buffer_builds += 1;
        }
    }
}

/// The uniform for a run, built from the same f32 setup the CPU's f32 path uses.
pub fn params_for(physics: &Physics, samples_per_dispatch: u32) -> Params {
    let su = RunSetup::<f32>::new(physics, &[0.0; GENOME_FLOATS], Scenario::Step);
    let levels = ResponseLevels::<f32>::new(&physics.response);
    Params {
        gravity: su.plant.gravity,
        dt: su.dt,
        half_dt: 0.5f32 * su.dt,
        sixth_dt: su.dt / 6.0f32,
        inv_dt: 1.0f32 / su.dt,
        mass: su.mass,
        hover_thrust: su.hover_thrust,
        min_thrust: su.min_thrust,
        altitude_sign: su.altitude_sign,
        max_position: su.max_position,
        max_velocity: su.max_velocity,
        max_tilt: su.max_tilt,
        max_rate: su.max_rate,
        feedforward: if su.feedforward {
            FEEDFORWARD_ON
        } else {
            FEEDFORWARD_OFF
        },
        mixing: match su.mixing {
            OuterMixing::ExactInverse => MIXING_EXACT_INVERSE,
            OuterMixing::PaperEq15 => MIXING_PAPER_EQ15,
        },
        outer_thrust: match su.outer_thrust {
            OuterThrust::Live => OUTER_THRUST_LIVE,
            OuterThrust::Hover => OUTER_THRUST_HOVER,
        },
        derivative: match su.derivative {
            Derivative::MeasuredRate => DERIVATIVE_MEASURED_RATE,
            Derivative::ErrorDifference => DERIVATIVE_ERROR_DIFFERENCE,
        },
        n_genomes: 0,
        n_instances: 0,
        samples_per_dispatch,
        one: 1.0,
        rates: match su.rates {
            RateSource::Kinematic => RATES_KINEMATIC,
            RateSource::BodyStates => RATES_BODY_STATES,
        },
        rise_low: levels.rise_low,
        rise_high: levels.rise_high,
        settling_band: levels.band,
        ring_len: 0,
        _pad1: 0,
        _pad2: 0,
    }
}

/// The instance table row of an instance: the f32 values of the CPU's f32 setup
/// (`RunSetup::<f32>`: plant, initial state, step sizes, rotor stage, loop gains, envelope
/// windows), the disturbance's constants cast from f64, its delay, and the flags of the paths
/// it needs.
pub fn instance_entry(physics: &Physics, inst: &Instance) -> InstanceEntry {
    let su = RunSetup::<f32>::new(physics, &[0.0; GENOME_FLOATS], *inst);
    let p = &su.plant;
    let x = su.initial_state();
    let d = &su.disturbance;
    let v3 = |a: [f32; 3]| [a[0], a[1], a[2], 0.0];
    let c3 = |a: [f64; 3]| [a[0] as f32, a[1] as f32, a[2] as f32, 0.0];
    let mut flags = 0;
    let mut e = InstanceEntry {
        gyro: v3(p.gyro),
        inv_i: v3(p.inv_i),
        wind_force: v3(p.wind_force),
        wind_torque: v3(p.wind_torque),
        init_pos: [x[0], x[1], x[2], 0.0],
        init_eul: [x[3], x[4], x[5], 0.0],
        init_vel: [x[6], x[7], x[8], 0.0],
        init_rate: [x[9], x[10], x[11], 0.0],
        step_size: su.step_size,
        inv_mass: p.inv_mass,
        code: inst.scenario.code(),
        steps: su.steps,
        stride: su.stride,
        osc_from: su.osc_from,
        ..InstanceEntry::zeroed()
    };
    // src/sim/step.rs zoh_sample: the controller's period h = dt * stride, in f32.
    let h = su.dt * su.stride as f32;
    e.ctrl_half_dt = 0.5f32 * h;
    e.ctrl_inv_dt = 1.0f32 / h;
    if let Some(g) = &d.gust {
        flags |= F_GUST;
        e.gust_dir = c3(g.direction);
        e.gust_amplitude = g.amplitude as f32;
        e.gust_start = g.start as f32;
        e.gust_length = g.length as f32;
    }
    if let Some(f) = &d.turbulence {
        flags |= F_TURBULENCE;
        // The shader steps the filter on 1 - decay (decay is close to 1 in f32).
        e.dryden_lag = c3(f.decay.map(|a| 1.0 - a));
        e.dryden_drive = c3(f.drive);
        e.dryden_w1 = c3(f.w1);
        e.dryden_w2 = c3(f.w2);
    }
    if let Some(n) = &d.noise {
        flags |= F_NOISE;
        e.noise_pos = c3([n[0], n[1], n[2]]);
        e.noise_eul = c3([n[3], n[4], n[5]]);
        e.noise_vel = c3([n[6], n[7], n[8]]);
        e.noise_rate = c3([n[9], n[10], n[11]]);
    }
    if let Some(r) = &su.rotors {
        flags |= F_ROTORS;
        e.rotor_b = r.b;
        e.rotor_bl = r.bl;
        e.rotor_d = r.d;
        e.rotor_inv_b = r.inv_b;
        e.rotor_inv_bl = r.inv_bl;
        e.rotor_inv_d = r.inv_d;
        e.rotor_max_sq = r.max_sq;
    }
    if let Some(l) = &su.motor_lag {
        flags |= F_MOTOR_LAG;
        e.motor_decay = l.decay;
        e.motor_mean = l.mean_factor;
    }
    let g = su.loop_gain;
    e.loop_gain_a = [g[0], g[1], g[2], 1.0];
    e.loop_gain_b = [g[3], g[4], g[5], 1.0];
    // e_0: what the lanes' first sample measures (no carry yet, true errors).
    let e0 = tracking_errors(&su, &su.reference(0.0).value, &x, &[0.0; N_STATES]);
    (e.response_scale, e.response_origin) = response_measure(e0);
    if let Some((l, n)) = inst.delay_periods() {
        (e.delay_loop, e.delay_periods) = (l as u32, n);
    }
    let w = EnvelopeWindows::new(su.steps);
    (e.env_from, e.env_len) = (w.from, w.len);
    let key = key_of(inst.seed);
    debug_assert_eq!(key, d.key);
    (e.key0, e.key1) = (key[0], key[1]);
    e.flags = flags;
    e
}

/// Most steps per run on the GPU (2^24: sample indices stay exact in f32).
pub const MAX_GPU_STEPS: u32 = super::MAX_F32_STEPS;

impl Evaluator for GpuEvaluator {
    fn name(&self) -> String {
        format!("gpu (f32, {})", self.ctx.summary)
    }

    fn evaluate(
        &mut self,
        physics: &Physics,
        genomes: &[Genome],
        instances: &[Instance],
    ) -> Result<Vec<RunCosts>, EvalError> {
        check_inputs(physics, genomes, instances)?;
        let result = self.evaluate_on_device(physics, genomes, instances);
        if self.readback_open {
            // The run failed while reading back: the staging buffer may still be mapped, and
            // copying into a mapped buffer would fail every later run. Build fresh buffers.
            self.buffers = None;
            self.readback_open = false;
        }
        result
    }
}

impl GpuEvaluator {
    fn evaluate_on_device(
        &mut self,
        physics: &Physics,
        genomes: &[Genome],
        instances: &[Instance],
    ) -> Result<Vec<RunCosts>, EvalError> {
        self.ctx.check_health()?;
        if genomes.is_empty() {
            return Ok(Vec::new());
        }
        let ns = instances.len();
        let max_groups = self.ctx.limits.max_compute_workgroups_per_dimension as usize;
        if ns > max_groups {
            return Err(EvalError::TooManyInstances {
                count: ns,
                max: max_groups,
                evaluator: "GPU",
                why: "the device's workgroups per grid dimension",
            });
        }
        check_f32_steps(physics, instances, "GPU")?;
        let entries: Vec<InstanceEntry> = instances
            .iter()
            .map(|i| instance_entry(physics, i))
            .collect();
        let every_stage = physics.reading.control_update == ControlUpdate::EveryStage;
        let mut variant = if self.hooks.all_paths {
            Variant::all_paths(every_stage)
        } else {
            Variant::for_instances(every_stage, &entries)
        };
        let response = !physics.response_off;
        variant.response = response;
        let envelope = variant.envelope;
        // Slots for the longest delay and this update's output (check_inputs refuses a delay
        // under every-stage).
        let longest = entries.iter().map(|e| e.delay_periods).max().unwrap_or(0);
        let ring_len = if longest > 0 { longest + 1 } else { 0 };
        let max_steps = entries.iter().map(|e| e.steps).max().unwrap_or(0);
        let spd = self.options.samples_per_dispatch;
        // Samples k = 0..=N: N + 1 of them.
        let dispatches = (max_steps as u64 + 1).div_ceil(spd as u64) as u32;
        let cap = self.chunk_cap(ns, ring_len, envelope);
        let per_chunk = genomes.len().min(cap);
        self.ensure_buffers(per_chunk, ns, (ring_len, envelope), cap);
        let mut params = params_for(physics, spd);
        params.n_instances = ns as u32;
        params.ring_len = ring_len;
        let ctx = self.ctx.clone();
        let pipeline = self.kernel.pipeline(&ctx, variant)?.clone();
        let b = self.buffers.as_ref().expect("buffers built");
        let (device, queue) = (&ctx.device, &ctx.queue);
        queue.write_buffer(&b.instances, 0, bytemuck::cast_slice(&entries));
        let mut out = Vec::with_capacity(genomes.len() * ns);
        let mut chunks = 0;
        let mut flat: Vec<f32> = Vec::with_capacity(per_chunk * GENOME_FLOATS);
        for (ci, chunk) in genomes.chunks(per_chunk).enumerate() {
            let n_inst = chunk.len() * ns;
            flat.clear();
            flat.extend(chunk.iter().flat_map(|g| g.iter().map(|&v| v as f32)));
            params.n_genomes = chunk.len() as u32;
            queue.write_buffer(&b.params, 0, bytemuck::bytes_of(&params));
            queue.write_buffer(&b.genomes, 0, bytemuck::cast_slice(&flat));
            // Poison the outputs: every element must be overwritten by this run.
            queue.write_buffer(&b.outputs, 0, bytemuck::cast_slice(&b.poison[..n_inst]));
            let out_bytes = (n_inst * size_of::<Output>()) as u64;
            let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
            let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("evaluate"),
            });
            // Zeroed states: the first dispatch initialises them (State::initialized == 0).
            enc.clear_buffer(&b.states, 0, Some((n_inst * size_of::<State>()) as u64));
            // Zeroed rings: a delayed loop applies 0 until its first output is due.
            if ring_len > 0 {
                enc.clear_buffer(&b.rings, 0, Some(n_inst as u64 * ring_len as u64 * 4));
            }
            // x: genomes, y: instances (a workgroup flies one instance).
            let groups = (chunk.len() as u32).div_ceil(WORKGROUP_SIZE);
            let run = self
                .hooks
                .debug_max_dispatches
                .unwrap_or(dispatches)
                .min(dispatches);
            for _ in 0..run {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("evaluate"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&pipeline);
                pass.set_bind_group(0, &b.bind_group, &[]);
                pass.dispatch_workgroups(groups, ns as u32, 1);
            }
            enc.copy_buffer_to_buffer(&b.outputs, 0, &b.staging, 0, out_bytes);
            let resp_bytes = if response {
                (n_inst * size_of::<ResponseState>()) as u64
            } else {
                0
            };
            if response {
                enc.copy_buffer_to_buffer(&b.responses, 0, &b.staging, out_bytes, resp_bytes);
            }
            let env_bytes = if envelope {
                (n_inst * size_of::<EnvelopeState>()) as u64
            } else {
                0
            };
            if envelope {
                let at = out_bytes + resp_bytes;
                enc.copy_buffer_to_buffer(&b.envelopes, 0, &b.staging, at, env_bytes);
            }
            queue.submit([enc.finish()]);
            let (tx, rx) = std::sync::mpsc::channel();
            let slice = b.staging.slice(..out_bytes + resp_bytes + env_bytes);
            self.readback_open = true;
            slice.map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send(r);
            });
            let polled = device.poll(wgpu::PollType::wait_indefinitely());
            if let Some(e) = pollster::block_on(scope.pop()) {
                return Err(GpuError::Dispatch {
                    source: WgpuError(e),
                }
                .into());
            }
            polled.map_err(|source| GpuError::Poll { source })?;
            ctx.check_health()?;
            match rx.recv() {
                Ok(Ok(())) => {}
                Ok(Err(source)) => return Err(GpuError::Map { source }.into()),
                Err(_) => return Err(GpuError::MapCallbackLost.into()),
            }
            type Readback = (Vec<Output>, Vec<ResponseState>, Vec<EnvelopeState>);
            let (outputs, responses, envelopes): Readback = {
                let view = slice
                    .get_mapped_range()
                    .map_err(|source| GpuError::MappedRange { source })?;
                let (o, rest) = view.split_at(out_bytes as usize);
                let (r, e) = rest.split_at(resp_bytes as usize);
                (
                    bytemuck::cast_slice(o).to_vec(),
                    bytemuck::cast_slice(r).to_vec(),
                    bytemuck::cast_slice(e).to_vec(),
                )
            };
            b.staging.unmap();
            self.readback_open = false;
            // The outputs are instance-major (pair j * chunk + g); the result genome-major.
            let clen = chunk.len();
            for gl in 0..clen {
                for (j, e) in entries.iter().enumerate() {
                    let o = &outputs[j * clen + gl];
                    let g = ci * per_chunk + gl;
                    let p = j * clen + gl;
                    out.push(costs_of(
                        physics,
                        (o, responses.get(p), envelopes.get(p)),
                        e,
                        (g, j, instances[j].scenario),
                        &params,
                        dispatches,
                    )?);
                }
            }
            chunks += 1;
        }
        self.stats = GpuRunStats {
            chunks,
            genomes_per_chunk: per_chunk,
            dispatches_per_chunk: dispatches,
            samples_per_dispatch: spd,
        };
        Ok(out)
    }
}

/// Checks one output (magic word, dispatch and sample counts) and scores it as
/// `RunState::lane_costs` does, with the step response and the envelope of its accumulators
/// when they ran; `what` is (genome, instance, scenario) for the messages.
fn costs_of(
    physics: &Physics,
    (o, response, envelope): (&Output, Option<&ResponseState>, Option<&EnvelopeState>),
    e: &InstanceEntry,
    (g, j, scenario): (usize, usize, Scenario),
    params: &Params,
    dispatches: u32,
) -> Result<RunCosts, EvalError> {
    if o.magic != OUT_MAGIC {
        return Err(GpuError::Unwritten {
            genome: g,
            instance: j,
            scenario,
        }
        .into());
    }
    if o.dispatches != dispatches {
        return Err(GpuError::MissingDispatches {
            genome: g,
            instance: j,
            scenario,
            ran: o.dispatches,
            expected: dispatches,
        }
        .into());
    }
    let diverged = o.diverged != 0;
    let samples_ok = if diverged {
        o.sample >= 1 && o.sample <= e.steps
    } else {
        o.sample == e.steps + 1
    };
    if !samples_ok {
        return Err(GpuError::StepMismatch {
            genome: g,
            instance: j,
            scenario,
            samples: o.sample,
            steps: e.steps,
            diverged,
            samples_per_dispatch: params.samples_per_dispatch,
        }
        .into());
    }
    let costs = RunCosts::score(
        physics,
        o.itae(),
        o.usqr(),
        crate::sim::oscillation_measure(o.oscillation_sums(), o.sample, e.osc_from, physics.sim.dt),
        diverged,
        o.sample.min(e.steps),
        e.steps,
    );
    // A diverged run's samples end at its divergence, as the lanes' do.
    let response = response.map(|r| {
        r.totals(e, params, o.sample)
            .response(o.sample, e.code == Scenario::Step.code())
    });
    Ok(RunCosts {
        response,
        envelope: envelope.map(EnvelopeState::envelope),
        ..costs
    })
}
