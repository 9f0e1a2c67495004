//! Native code for a [`Tape`](crate::ir::Tape), generated with Cranelift.
//!
//! [`JitFunction::new`] compiles a tape in two tiers. The **quick** tier is one batch kernel
//! over structure-of-arrays inputs, one `f32x4` vector per loop iteration, compiled with
//! Cranelift's single-pass register allocator: it is callable within a few milliseconds, and
//! single points run through it too. The **optimised** tier, compiled at once on a background
//! thread and swapped in when ready, is a single-point kernel and a batch kernel with four
//! vectors in flight per iteration, register-allocated by the backtracking allocator (about
//! 1.4x the quick kernel's throughput on small shapes, up to 2.5x on large ones). Both tiers
//! emit the same operations per lane, so they return the same values: when the swap happens is
//! unobservable. On first use come a forward-mode gradient over `f32x4` dual numbers (used for
//! one point or many) and an `f64` value-and-gradient kernel for optimisers.
//! [`compile_object`] writes the optimised code ahead of time as a relocatable object file
//! with C entry points (see [`c_header`]); [`clif_text`] shows the Cranelift IR.
//!
//! ```
//! use flock_compiler::ir::{Axis, BinaryOp, Graph, UnaryOp};
//! use flock_compiler::jit::JitFunction;
//!
//! // The unit sphere: sqrt(x^2 + y^2 + z^2) - 1
//! let mut g = Graph::new();
//! let (x, y, z) = (g.input(Axis::X), g.input(Axis::Y), g.input(Axis::Z));
//! let (x2, y2, z2) = (g.unary(UnaryOp::Square, x), g.unary(UnaryOp::Square, y), g.unary(UnaryOp::Square, z));
//! let s = g.binary(BinaryOp::Add, x2, y2);
//! let s = g.binary(BinaryOp::Add, s, z2);
//! let r = g.unary(UnaryOp::Sqrt, s);
//! let one = g.constant(1.0);
//! let d = g.binary(BinaryOp::Sub, r, one);
//! let f = JitFunction::new(&g.tape(d))?;
//!
//! assert_eq!(f.eval(3.0, 4.0, 0.0), 4.0);
//!
//! let xs = [0.0, 2.0, 0.0];
//! let ys = [0.0, 0.0, 0.5];
//! let zs = [0.0, 0.0, 0.0];
//! let mut out = [0.0; 3];
//! f.eval_batch(&xs, &ys, &zs, &mut out);
//! assert_eq!(out, [-1.0, 1.0, -0.5]);
//!
//! let (v, grad) = f.eval_grad(3.0, 4.0, 0.0);
//! assert_eq!(v, 4.0);
//! assert!((grad[0] - 0.6).abs() < 1e-6 && (grad[1] - 0.8).abs() < 1e-6);
//!
//! let (v, grad) = f.eval_grad_f64([0.0, 0.0, 2.0]);
//! assert_eq!((v, grad), (1.0, [0.0, 0.0, 1.0]));
//! # Ok::<(), flock_compiler::jit::JitError>(())
//! ```
//!
//! # Accuracy
//! The `f32` kernels compute every tape operation in `f32`. Arithmetic, `sqrt`, `abs`,
//! `min`/`max` (NaN-propagating, like the IR; of `+0` and `-0` either may come out),
//! `floor`/`ceil`/`round` (half to even) and the comparisons are exact instructions, so they
//! equal the IR's definitions evaluated in `f32` bit for bit and differ from the `f64`
//! interpreter only by the rounding of `f32` (and by overflow: `mod` of a huge quotient).
//! Single points are evaluated in one lane of the same vector code as the batch kernels, so
//! [`JitFunction::eval`] and [`JitFunction::eval_batch`] agree bit for bit. The transcendental functions are inline
//! polynomial approximations whose error bounds are documented in `math.rs`: 2-3 ulp (pow:
//! more for results with large exponents). The `f64` kernel calls `libm` for the
//! transcendentals and agrees with [`Tape::eval_grad`](crate::ir::Tape::eval_grad) to rounding.
//!
//! # Memory protection
//! Code is written into pages mapped read-write by cranelift-jit's default memory provider
//! (`SystemMemoryProvider`) and switched to read-execute by `finalize_definitions` before any
//! pointer to it is taken; no page is ever writable and executable at once (W^X). This module
//! selects no other provider.

mod lower;
// The coefficients are written as published (Cephes) and the reduction constants to their full
// f64 precision; the emitter rounds them to f32.
#[allow(clippy::excessive_precision)]
mod math;
mod object;

use std::mem::ManuallyDrop;
use std::sync::mpsc::{self, Sender};
use std::sync::{Arc, Condvar, Mutex, OnceLock, Weak};

use cranelift_codegen::ir::UserFuncName;
use cranelift_codegen::isa::OwnedTargetIsa;
use cranelift_codegen::settings::{self, Configurable};
use cranelift_frontend::FunctionBuilderContext;
use cranelift_jit::{JITBuilder, JITModule};
use cranelift_module::{Linkage, Module};

use crate::ir::Tape;
pub use lower::BOX_UNROLL;
use lower::{Kernel, Libm, Target};

pub use object::{c_header, clif_text, compile_object};

/// Vectors of four lanes evaluated per iteration of the optimised batch loop.
const UNROLL: usize = 4;
/// Points per iteration of the optimised value batch kernel.
const STEP: usize = 4 * UNROLL;
/// Points per iteration of the quick batch kernel (one vector).
const QUICK_STEP: usize = 4;
/// Points per iteration of the gradient batch kernel.
const GRAD_STEP: usize = 4 * lower::GRAD_UNROLL;

/// Why a tape could not be compiled.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum JitError {
    /// Cranelift has no back end for the machine this runs on.
    #[error("cranelift does not support this host: {0}")]
    UnsupportedHost(String),
    /// The target triple is unknown, or its back end is not compiled in.
    #[error("unsupported target `{triple}`: {reason}")]
    UnsupportedTarget {
        /// The triple that was asked for.
        triple: String,
        /// What Cranelift said.
        reason: String,
    },
    /// A tape instruction uses a slot that is not computed before it.
    #[error("tape instruction {index} uses slot {operand}, which is not computed before it")]
    InvalidTape {
        /// The instruction.
        index: usize,
        /// The operand slot it refers to.
        operand: u32,
    },
    /// Cranelift's verifier rejected a generated function, or code generation failed.
    #[error("cranelift failed to compile `{function}`: {message}")]
    Codegen {
        /// The kernel being compiled.
        function: &'static str,
        /// Cranelift's message.
        message: String,
    },
    /// Writing the object file failed.
    #[error("failed to write the object file: {0}")]
    Object(String),
}

/// Declares the entry point of one kernel: its function without a time argument (a static
/// tape's kernels, exactly as before time existed) or with one, last (a dynamic tape's).
macro_rules! entry_point {
    ($(#[$doc:meta])* $name:ident($($arg:ident: $ty:ty),*) $(-> $ret:ty)?; time: $t:ty) => {
        $(#[$doc])*
        #[derive(Clone, Copy)]
        enum $name {
            Static(unsafe extern "C" fn($($ty),*) $(-> $ret)?),
            Timed(unsafe extern "C" fn($($ty,)* $t) $(-> $ret)?),
        }

        impl $name {
            /// # Safety
            /// `ptr` is the entry of a finalized (read-execute) function built with exactly
            /// this kernel's signature, with a time argument if and only if `timed`, in the
            /// ISA's default calling convention, which is `extern "C"` on every supported
            /// target.
            unsafe fn from_ptr(ptr: *const u8, timed: bool) -> Self {
                // SAFETY: the caller's promise.
                unsafe {
                    if timed {
                        $name::Timed(std::mem::transmute::<
                            *const u8,
                            unsafe extern "C" fn($($ty,)* $t) $(-> $ret)?,
                        >(ptr))
                    } else {
                        $name::Static(std::mem::transmute::<
                            *const u8,
                            unsafe extern "C" fn($($ty),*) $(-> $ret)?,
                        >(ptr))
                    }
                }
            }

            /// Where the kernel's code starts (to check its page's permissions).
            #[cfg(test)]
            #[allow(dead_code)]
            fn address(self) -> usize {
                match self {
                    $name::Static(f) => f as usize,
                    $name::Timed(f) => f as usize,
                }
            }

            /// Calls the kernel; a static one ignores `t`.
            ///
            /// # Safety
            /// The pointer arguments must be valid for what the kernel reads and writes.
            #[allow(clippy::too_many_arguments)]
            #[inline]
            unsafe fn call(self, $($arg: $ty,)* t: $t) $(-> $ret)? {
                // SAFETY: the caller's promise.
                unsafe {
                    match self {
                        $name::Static(f) => f($($arg),*),
                        $name::Timed(f) => f($($arg,)* t),
                    }
                }
            }
        }
    };
}

entry_point!(
    /// `fn(x, y, z) -> f`
    ScalarFn(x: f32, y: f32, z: f32) -> f32; time: f32
);
entry_point!(
    /// `fn(xs, ys, zs, out, n)`
    BatchFn(xs: *const f32, ys: *const f32, zs: *const f32, out: *mut f32, n: usize); time: f32
);
entry_point!(
    /// `fn(xs, nx, ys, ny, zs, nz, out, stride_y, stride_z)`
    BoxFn(
        xs: *const f32,
        nx: usize,
        ys: *const f32,
        ny: usize,
        zs: *const f32,
        nz: usize,
        out: *mut f32,
        stride_y: usize,
        stride_z: usize
    ); time: f32
);
entry_point!(
    /// `fn(xs, ys, zs, out, dx, dy, dz, n)`
    GradBatchFn(
        xs: *const f32,
        ys: *const f32,
        zs: *const f32,
        out: *mut f32,
        dx: *mut f32,
        dy: *mut f32,
        dz: *mut f32,
        n: usize
    ); time: f32
);
entry_point!(
    /// `fn(x, y, z, grad) -> f`, in `f64`
    GradF64Fn(x: f64, y: f64, z: f64, grad: *mut f64) -> f64; time: f64
);

/// A tape compiled to native code for this machine.
///
/// All kernels are pure functions of their arguments, so one `JitFunction` can be shared by
/// any number of threads. The code is freed when it is dropped. See the [module
/// docs](self) for the two tiers: results never depend on which one runs.
///
/// ```
/// use flock_compiler::ir::{Axis, BinaryOp, Graph, UnaryOp};
/// use flock_compiler::jit::JitFunction;
///
/// // |x| - 1, a slab of half-width 1
/// let mut g = Graph::new();
/// let x = g.input(Axis::X);
/// let ax = g.unary(UnaryOp::Abs, x);
/// let one = g.constant(1.0);
/// let d = g.binary(BinaryOp::Sub, ax, one);
/// let f = JitFunction::new(&g.tape(d))?;
///
/// assert_eq!(f.eval(-3.0, 7.0, 7.0), 2.0);
/// assert_eq!(f.eval_grad(-3.0, 0.0, 0.0), (2.0, [-1.0, 0.0, 0.0]));
/// let xs: Vec<f32> = (0..37).map(|i| i as f32).collect();
/// let mut out = vec![0.0; 37];
/// f.eval_batch(&xs, &xs, &xs, &mut out);
/// assert_eq!(out[36], 35.0);
///
/// // Benchmarks wait for the optimised tier; nothing else needs to.
/// f.wait_optimized()?;
/// assert!(f.is_optimized());
/// assert_eq!(f.eval(-3.0, 7.0, 7.0), 2.0);
/// # Ok::<(), flock_compiler::jit::JitError>(())
/// ```
pub struct JitFunction {
    quick: Quick,
    /// Filled in by the background compiler; `None` for [`Tiers::QuickOnly`].
    optimized: Option<Arc<OptimizedSlot>>,
    /// Kept for the gradient kernels, compiled on first use, and the fallback if they fail.
    tape: Arc<Tape>,
    /// Shared with the background compiler when asked to prepare them
    /// ([`JitFunction::prepare_gradients`]).
    gradients: Arc<OnceLock<Result<Gradients, JitError>>>,
    /// The box kernel, compiled when asked ([`JitFunction::prepare_boxes`],
    /// [`JitFunction::compile_boxes`]).
    boxes: Arc<OnceLock<Result<Boxes, JitError>>>,
}

/// Which tiers [`JitFunction::with_tiers`] compiles, and when.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Tiers {
    /// The quick kernel now, the optimised kernels on a background thread (what
    /// [`JitFunction::new`] does).
    #[default]
    Background,
    /// Both now: returns once the optimised kernels are in place (or failed to compile).
    Blocking,
    /// The quick kernel only (to compare the tiers, or to measure the quick one).
    QuickOnly,
}

/// The quick tier: one batch kernel, one vector per iteration.
struct Quick {
    _code: CodeModule,
    batch: BatchFn,
}

/// The optimised tier.
struct Optimized {
    _code: CodeModule,
    scalar: ScalarFn,
    batch: BatchFn,
}

/// Where the background compiler leaves the optimised kernels.
struct OptimizedSlot {
    kernels: OnceLock<Result<Optimized, JitError>>,
    /// Held while filling and while checking before a wait, so no wake-up is missed.
    lock: Mutex<()>,
    filled: Condvar,
}

impl OptimizedSlot {
    fn new() -> Self {
        OptimizedSlot {
            kernels: OnceLock::new(),
            lock: Mutex::new(()),
            filled: Condvar::new(),
        }
    }

    fn fill(&self, kernels: Result<Optimized, JitError>) {
        let _guard = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        let _ = self.kernels.set(kernels);
        self.filled.notify_all();
    }

    /// The kernels, if they are ready and compiled.
    fn ready(&self) -> Option<&Optimized> {
        self.kernels.get().and_then(|k| k.as_ref().ok())
    }

    fn wait(&self) -> &Result<Optimized, JitError> {
        let mut guard = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some(kernels) = self.kernels.get() {
                return kernels;
            }
            guard = self.filled.wait(guard).unwrap_or_else(|e| e.into_inner());
        }
    }
}

/// A request to the background compiler. Slots are weak: a function dropped before its turn
/// costs nothing (property tests compile thousands).
enum Job {
    Optimize {
        tape: Arc<Tape>,
        slot: Weak<OptimizedSlot>,
    },
    Gradients {
        tape: Arc<Tape>,
        slot: Weak<OnceLock<Result<Gradients, JitError>>>,
    },
    Boxes {
        tape: Arc<Tape>,
        slot: Weak<OnceLock<Result<Boxes, JitError>>>,
    },
}

/// Runs `compile`, turning a panic inside Cranelift into an error: it must not leave a waiter
/// blocked, nor end the background thread.
fn unpanicked<T>(
    function: &'static str,
    compile: impl FnOnce() -> Result<T, JitError> + std::panic::UnwindSafe,
) -> Result<T, JitError> {
    std::panic::catch_unwind(compile).unwrap_or_else(|_| {
        Err(JitError::Codegen {
            function,
            message: "the code generator panicked".into(),
        })
    })
}

/// Hands `job` to the background compiler; `false` if there is none.
fn queue(job: Job) -> bool {
    background_compiler().is_some_and(|worker| {
        let sender = worker.lock().unwrap_or_else(|e| e.into_inner());
        sender.send(job).is_ok()
    })
}

/// The one background compiler thread, started on first use; `None` if it could not be.
fn background_compiler() -> Option<&'static Mutex<Sender<Job>>> {
    static WORKER: OnceLock<Option<Mutex<Sender<Job>>>> = OnceLock::new();
    WORKER
        .get_or_init(|| {
            let (tx, rx) = mpsc::channel::<Job>();
            std::thread::Builder::new()
                .name("flock-jit".into())
                .spawn(move || {
                    for job in rx {
                        match job {
                            Job::Optimize { tape, slot } => {
                                if let Some(slot) = slot.upgrade() {
                                    slot.fill(unpanicked("flock_sdf_batch", || {
                                        compile_optimized(&tape)
                                    }));
                                }
                            }
                            Job::Gradients { tape, slot } => {
                                if let Some(slot) = slot.upgrade() {
                                    slot.get_or_init(|| {
                                        unpanicked("flock_sdf_grad_batch", || {
                                            compile_gradients(&tape)
                                        })
                                    });
                                }
                            }
                            Job::Boxes { tape, slot } => {
                                if let Some(slot) = slot.upgrade() {
                                    slot.get_or_init(|| {
                                        unpanicked("flock_sdf_box", || compile_boxes(&tape))
                                    });
                                }
                            }
                        }
                    }
                })
                .ok()
                .map(|_| Mutex::new(tx))
        })
        .as_ref()
}

/// The box kernel ([`JitFunction::eval_box`]).
struct Boxes {
    _code: CodeModule,
    grid_box: BoxFn,
}

/// The gradient kernels, compiled by [`JitFunction::compile_gradients`] or on first use.
struct Gradients {
    _code: CodeModule,
    grad_batch: GradBatchFn,
    grad_f64: GradF64Fn,
}

/// Finalized code; freed when dropped.
struct CodeModule(ManuallyDrop<JITModule>);

// SAFETY: after `finalize_definitions` the module is never used again except to free its memory
// in `Drop`, which has exclusive access; the generated functions read only their arguments
// and write only through the output pointers each call passes, so concurrent calls are fine.
unsafe impl Send for CodeModule {}
// SAFETY: see `Send`: a `&CodeModule` gives access to nothing.
unsafe impl Sync for CodeModule {}

impl Drop for CodeModule {
    fn drop(&mut self) {
        // SAFETY: the module is taken exactly once, here; the function pointers into its code
        // live only in the struct that owns this module (`Quick`, `Optimized` or `Gradients`)
        // and are copied out only for calls made through a borrow of it; it is being
        // dropped, so no call is running and none can follow.
        unsafe { ManuallyDrop::take(&mut self.0).free_memory() }
    }
}

// SAFETY: the function pointers are to pure code in `CodeModule`s the struct owns, directly or
// through the shared slot (see `CodeModule`'s `Send`/`Sync`); the tape, the locks and the
// `OnceLock`s are `Send + Sync` themselves.
unsafe impl Send for JitFunction {}
// SAFETY: as for `Send`.
unsafe impl Sync for JitFunction {}

impl std::fmt::Debug for JitFunction {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("JitFunction")
            .field("tape_len", &self.tape.ops.len())
            .field("optimized", &self.is_optimized())
            .field("gradients_compiled", &self.gradients.get().is_some())
            .field("boxes_compiled", &self.boxes.get().is_some())
            .finish_non_exhaustive()
    }
}

/// Which register allocator an ISA uses.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Regalloc {
    /// Linear time, more spills: the quick tier.
    SinglePass,
    /// Better code, super-linear time: the optimised tier and the gradients.
    Backtracking,
}

/// The host ISA with Flock's settings, built once per process and allocator.
fn host_isa(regalloc: Regalloc) -> Result<OwnedTargetIsa, JitError> {
    static ISAS: [OnceLock<Result<OwnedTargetIsa, JitError>>; 2] =
        [OnceLock::new(), OnceLock::new()];
    let (slot, algorithm) = match regalloc {
        Regalloc::SinglePass => (&ISAS[0], "single_pass"),
        Regalloc::Backtracking => (&ISAS[1], "backtracking"),
    };
    slot.get_or_init(|| {
        let host = |e: &dyn std::fmt::Display| JitError::UnsupportedHost(e.to_string());
        let mut flags = settings::builder();
        // The quick tier skips Cranelift's e-graph optimiser (the tape is already optimised;
        // measured: no slower) and, in release builds, its verifier (a third of the quick
        // tier's compile time). Debug builds, and so every test, verify both tiers; the
        // optimised tier, compiled from the same lowering, is always verified.
        let (opt_level, verify) = match regalloc {
            Regalloc::SinglePass => ("none", cfg!(debug_assertions)),
            Regalloc::Backtracking => ("speed", true),
        };
        let verify = if verify { "true" } else { "false" };
        for (name, value) in [
            ("opt_level", opt_level),
            ("enable_verifier", verify),
            ("is_pic", "false"),
            ("regalloc_algorithm", algorithm),
        ] {
            flags.set(name, value).map_err(|e| host(&e))?;
        }
        let isa = cranelift_native::builder().map_err(|e| host(&e))?;
        isa.finish(settings::Flags::new(flags))
            .map_err(|e| host(&e))
    })
    .clone()
}

/// Code-generation choices for an ISA.
pub(crate) fn target_for(isa: &OwnedTargetIsa) -> Target {
    let fma = isa.name() == "aarch64"
        || isa
            .isa_flags()
            .iter()
            .any(|f| f.name == "has_fma" && f.as_bool() == Some(true));
    Target {
        frontend: isa.frontend_config(),
        fma,
        unroll: UNROLL,
    }
}

extern "C" fn libm_sin(x: f64) -> f64 {
    libm::sin(x)
}
extern "C" fn libm_cos(x: f64) -> f64 {
    libm::cos(x)
}
extern "C" fn libm_tan(x: f64) -> f64 {
    libm::tan(x)
}
extern "C" fn libm_asin(x: f64) -> f64 {
    libm::asin(x)
}
extern "C" fn libm_acos(x: f64) -> f64 {
    libm::acos(x)
}
extern "C" fn libm_atan(x: f64) -> f64 {
    libm::atan(x)
}
extern "C" fn libm_exp(x: f64) -> f64 {
    libm::exp(x)
}
extern "C" fn libm_ln(x: f64) -> f64 {
    libm::log(x)
}
extern "C" fn libm_atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}
extern "C" fn libm_pow(a: f64, b: f64) -> f64 {
    libm::pow(a, b)
}

fn libm_addresses() -> Libm {
    Libm {
        sin: libm_sin as *const () as usize,
        cos: libm_cos as *const () as usize,
        tan: libm_tan as *const () as usize,
        asin: libm_asin as *const () as usize,
        acos: libm_acos as *const () as usize,
        atan: libm_atan as *const () as usize,
        exp: libm_exp as *const () as usize,
        ln: libm_ln as *const () as usize,
        atan2: libm_atan2 as *const () as usize,
        pow: libm_pow as *const () as usize,
    }
}

pub(crate) fn validate(tape: &Tape) -> Result<(), JitError> {
    lower::validate(tape).map_err(|(index, operand)| JitError::InvalidTape { index, operand })
}

pub(crate) fn codegen_error(
    function: &'static str,
) -> impl Fn(cranelift_module::ModuleError) -> JitError {
    move |e| JitError::Codegen {
        function,
        message: format!("{e:?}"),
    }
}

/// Compiles `kernels` of a validated `tape` into one finalized module; returns it with the
/// kernels' entry points in order. The kernels take a time argument if the tape reads the
/// time ([`Tape::reads_time`]). `unroll` is the vectors per iteration of value batch loops.
fn compile_kernels(
    tape: &Tape,
    kernels: &[(&'static str, Kernel)],
    regalloc: Regalloc,
    unroll: usize,
) -> Result<(CodeModule, Vec<*const u8>), JitError> {
    let isa = host_isa(regalloc)?;
    let target = Target {
        unroll,
        ..target_for(&isa)
    };
    let mut module = JITModule::new(JITBuilder::with_isa(
        isa,
        cranelift_module::default_libcall_names(),
    ));
    let mut ctx = module.make_context();
    let mut fctx = FunctionBuilderContext::new();
    let mut ids = Vec::with_capacity(kernels.len());
    let timed = tape.reads_time();
    for &(name, kernel) in kernels {
        let err = codegen_error(name);
        let id = module
            .declare_function(name, Linkage::Local, &kernel.signature(&target, timed))
            .map_err(&err)?;
        let fname = UserFuncName::user(0, id.as_u32());
        ctx.func = lower::build(
            tape,
            kernel,
            timed,
            &target,
            Some(libm_addresses()),
            fname,
            &mut fctx,
        );
        module.define_function(id, &mut ctx).map_err(&err)?;
        module.clear_context(&mut ctx);
        ids.push(id);
    }
    module
        .finalize_definitions()
        .map_err(codegen_error("finalize"))?;
    let ptrs = ids
        .iter()
        .map(|id| module.get_finalized_function(*id))
        .collect();
    Ok((CodeModule(ManuallyDrop::new(module)), ptrs))
}

/// Compiles the quick tier: single-pass register allocation, falling back to backtracking if
/// that allocator fails (it is the less travelled path in Cranelift).
fn compile_quick(tape: &Tape) -> Result<Quick, JitError> {
    let kernels = [("flock_sdf_batch_quick", Kernel::BatchSoa)];
    let (code, ptrs) = compile_kernels(tape, &kernels, Regalloc::SinglePass, 1)
        .or_else(|_| compile_kernels(tape, &kernels, Regalloc::Backtracking, 1))?;
    let timed = tape.reads_time();
    // SAFETY: the pointer is the entry of the function `compile_kernels` built for this
    // kernel, with a time argument if and only if the tape reads the time.
    let batch = unsafe { BatchFn::from_ptr(ptrs[0], timed) };
    Ok(Quick { _code: code, batch })
}

/// Compiles the optimised tier.
fn compile_optimized(tape: &Tape) -> Result<Optimized, JitError> {
    let (code, ptrs) = compile_kernels(
        tape,
        &[
            ("flock_sdf", Kernel::Scalar),
            ("flock_sdf_batch", Kernel::BatchSoa),
        ],
        Regalloc::Backtracking,
        UNROLL,
    )?;
    let timed = tape.reads_time();
    // SAFETY: as in `compile_quick`.
    let (scalar, batch) = unsafe {
        (
            ScalarFn::from_ptr(ptrs[0], timed),
            BatchFn::from_ptr(ptrs[1], timed),
        )
    };
    Ok(Optimized {
        _code: code,
        scalar,
        batch,
    })
}

/// Compiles the box kernel.
fn compile_boxes(tape: &Tape) -> Result<Boxes, JitError> {
    let (code, ptrs) = compile_kernels(
        tape,
        &[("flock_sdf_box", Kernel::Box)],
        Regalloc::Backtracking,
        UNROLL,
    )?;
    // SAFETY: as in `compile_quick`.
    let grid_box = unsafe { BoxFn::from_ptr(ptrs[0], tape.reads_time()) };
    Ok(Boxes {
        _code: code,
        grid_box,
    })
}

/// Compiles the gradient kernels.
fn compile_gradients(tape: &Tape) -> Result<Gradients, JitError> {
    let (code, ptrs) = compile_kernels(
        tape,
        &[
            ("flock_sdf_grad_batch", Kernel::GradBatchSoa),
            ("flock_sdf_grad_f64", Kernel::GradF64),
        ],
        Regalloc::Backtracking,
        UNROLL,
    )?;
    let timed = tape.reads_time();
    // SAFETY: as in `compile_quick`.
    let (grad_batch, grad_f64) = unsafe {
        (
            GradBatchFn::from_ptr(ptrs[0], timed),
            GradF64Fn::from_ptr(ptrs[1], timed),
        )
    };
    Ok(Gradients {
        _code: code,
        grad_batch,
        grad_f64,
    })
}

impl JitFunction {
    /// Compiles `tape` for this machine: the quick tier now, the optimised tier on a
    /// background thread (swapped in when ready), the gradient kernels when first needed (or
    /// at [`compile_gradients`](JitFunction::compile_gradients)), so that value-only work
    /// (evaluating, meshing, rendering) never waits for them.
    ///
    /// An empty tape compiles to functions returning NaN, like [`Tape::eval`].
    pub fn new(tape: &Tape) -> Result<Self, JitError> {
        Self::with_tiers(tape, Tiers::Background)
    }

    /// Compiles `tape` with the tiers `tiers` says (see [`Tiers`]).
    pub fn with_tiers(tape: &Tape, tiers: Tiers) -> Result<Self, JitError> {
        validate(tape)?;
        let quick = compile_quick(tape)?;
        let tape = Arc::new(tape.clone());
        let optimized = match tiers {
            Tiers::QuickOnly => None,
            Tiers::Background | Tiers::Blocking => {
                let slot = Arc::new(OptimizedSlot::new());
                let queued = tiers == Tiers::Background
                    && queue(Job::Optimize {
                        tape: Arc::clone(&tape),
                        slot: Arc::downgrade(&slot),
                    });
                if !queued {
                    slot.fill(compile_optimized(&tape));
                }
                Some(slot)
            }
        };
        Ok(JitFunction {
            quick,
            optimized,
            tape,
            gradients: Arc::new(OnceLock::new()),
            boxes: Arc::new(OnceLock::new()),
        })
    }

    /// Blocks until the optimised tier is in place. Returns its compile error if it failed
    /// (the quick tier then stays in use, with the same results); returns at once for
    /// [`Tiers::QuickOnly`].
    pub fn wait_optimized(&self) -> Result<(), JitError> {
        match &self.optimized {
            Some(slot) => slot.wait().as_ref().map(|_| ()).map_err(Clone::clone),
            None => Ok(()),
        }
    }

    /// Whether calls now run the optimised tier.
    pub fn is_optimized(&self) -> bool {
        self.optimized_kernels().is_some()
    }

    fn optimized_kernels(&self) -> Option<&Optimized> {
        self.optimized.as_deref().and_then(OptimizedSlot::ready)
    }

    /// Compiles the gradient kernels now if they are not yet (they are otherwise compiled on
    /// the first gradient call). If code generation fails, the gradient methods fall back to
    /// the reference interpreter, and this returns the error.
    pub fn compile_gradients(&self) -> Result<(), JitError> {
        match self.gradients() {
            Ok(_) => Ok(()),
            Err(e) => Err(e.clone()),
        }
    }

    /// Starts compiling the gradient kernels on the background thread, so that a caller who
    /// will need them (the distributor, the flight) finds them ready after its other set-up
    /// work. A gradient call made before they are done waits for them.
    pub fn prepare_gradients(&self) {
        if self.gradients.get().is_some() {
            return;
        }
        let _ = queue(Job::Gradients {
            tape: Arc::clone(&self.tape),
            slot: Arc::downgrade(&self.gradients),
        });
    }

    /// Starts compiling the box kernel of [`JitFunction::eval_box`] on the background
    /// thread; boxes go through the batch kernels until it is in.
    pub fn prepare_boxes(&self) {
        if self.boxes.get().is_some() {
            return;
        }
        let queued = queue(Job::Boxes {
            tape: Arc::clone(&self.tape),
            slot: Arc::downgrade(&self.boxes),
        });
        if !queued {
            let _ = self.compile_boxes();
        }
    }

    /// Compiles the box kernel now if it is not yet (waiting for the background thread if it
    /// is at it). If code generation fails, boxes keep going through the batch kernels, and
    /// this returns the error.
    pub fn compile_boxes(&self) -> Result<(), JitError> {
        match self.boxes.get_or_init(|| compile_boxes(&self.tape)) {
            Ok(_) => Ok(()),
            Err(e) => Err(e.clone()),
        }
    }

    fn gradients(&self) -> &Result<Gradients, JitError> {
        self.gradients.get_or_init(|| compile_gradients(&self.tape))
    }

    /// Whether the compiled tape reads the time `t` ([`Tape::reads_time`]): only then do the
    /// `_t` methods' times matter.
    pub fn reads_time(&self) -> bool {
        self.tape.reads_time()
    }

    /// The value at one point at time 0.
    pub fn eval(&self, x: f32, y: f32, z: f32) -> f32 {
        self.eval_t(x, y, z, 0.0)
    }

    /// The value at one point at time `t_s` (seconds).
    pub fn eval_t(&self, x: f32, y: f32, z: f32, t_s: f32) -> f32 {
        if let Some(k) = self.optimized_kernels() {
            // SAFETY: the function takes its floats by value and touches no memory.
            return unsafe { k.scalar.call(x, y, z, t_s) };
        }
        // One vector with the point in every lane, like the optimised scalar kernel.
        let (xs, ys, zs) = ([x; QUICK_STEP], [y; QUICK_STEP], [z; QUICK_STEP]);
        let mut out = [0.0f32; QUICK_STEP];
        // SAFETY: the kernel reads `QUICK_STEP` floats from each input array and writes as
        // many to `out`.
        unsafe {
            self.quick.batch.call(
                xs.as_ptr(),
                ys.as_ptr(),
                zs.as_ptr(),
                out.as_mut_ptr(),
                QUICK_STEP,
                t_s,
            )
        }
        out[0]
    }

    /// `out[i] = f(xs[i], ys[i], zs[i])` at time 0 for every `i`, four lanes at a time.
    ///
    /// # Panics
    /// If the four slices do not have the same length.
    pub fn eval_batch(&self, xs: &[f32], ys: &[f32], zs: &[f32], out: &mut [f32]) {
        self.eval_batch_t(xs, ys, zs, 0.0, out)
    }

    /// `out[i] = f(xs[i], ys[i], zs[i])` at time `t_s` for every `i`, four lanes at a time.
    ///
    /// # Panics
    /// If the four slices do not have the same length.
    pub fn eval_batch_t(&self, xs: &[f32], ys: &[f32], zs: &[f32], t_s: f32, out: &mut [f32]) {
        let n = out.len();
        assert!(
            xs.len() == n && ys.len() == n && zs.len() == n,
            "eval_batch: input lengths {}, {}, {} differ from the output length {n}",
            xs.len(),
            ys.len(),
            zs.len()
        );
        let (kernel, step) = match self.optimized_kernels() {
            Some(k) => (k.batch, STEP),
            None => (self.quick.batch, QUICK_STEP),
        };
        let main = n - n % step;
        // SAFETY: the kernel reads `main <= n` floats from each input and writes as many to
        // `out`, all of which the slices own; `out` does not alias the inputs (`&mut`).
        unsafe {
            kernel.call(
                xs.as_ptr(),
                ys.as_ptr(),
                zs.as_ptr(),
                out.as_mut_ptr(),
                main,
                t_s,
            )
        }
        if main < n {
            // The last `n % step` points, padded to one step (the kernels have no tail loop).
            let rest = n - main;
            let mut buf = [[0.0f32; STEP]; 4];
            for (b, src) in buf.iter_mut().zip([xs, ys, zs]) {
                b[..rest].copy_from_slice(&src[main..]);
            }
            let [bx, by, bz, bo] = &mut buf;
            // SAFETY: as above, on four local arrays of `STEP >= step` floats.
            unsafe {
                kernel.call(
                    bx.as_ptr(),
                    by.as_ptr(),
                    bz.as_ptr(),
                    bo.as_mut_ptr(),
                    step,
                    t_s,
                )
            }
            out[main..].copy_from_slice(&bo[..rest]);
        }
    }

    /// `out[i] = f(xs[i], y, z)` for every `i`: one row of a grid (see
    /// [`JitFunction::eval_box`]).
    ///
    /// # Panics
    /// If `xs` and `out` do not have the same length.
    pub fn eval_row(&self, xs: &[f32], y: f32, z: f32, out: &mut [f32]) {
        assert_eq!(
            xs.len(),
            out.len(),
            "eval_row: {} xs for {} outputs",
            xs.len(),
            out.len()
        );
        self.eval_box(xs, &[y], &[z], out, [xs.len(), xs.len()]);
    }

    /// A box of a grid: `out[k * strides[1] + j * strides[0] + i] = f(xs[i], ys[j], zs[k])`
    /// for every `i`, `j`, `k`, at time 0 (grids show a dynamic shape through
    /// [`Tape::at_time`]). The box kernel ([`JitFunction::prepare_boxes`],
    /// [`JitFunction::compile_boxes`]) computes what depends on z alone once per layer (a
    /// twist's sine and cosine of z), what depends on y and z once per row, and loops over x
    /// for the rest; its values are those of [`JitFunction::eval_batch`], bit for bit. Until
    /// it is compiled, rows go through the batch kernels.
    ///
    /// ```
    /// use flock_compiler::ir::{Axis, BinaryOp, Graph};
    /// use flock_compiler::jit::JitFunction;
    ///
    /// // x + 10 y + 100 z
    /// let mut g = Graph::new();
    /// let (x, y, z) = (g.input(Axis::X), g.input(Axis::Y), g.input(Axis::Z));
    /// let (ten, hundred) = (g.constant(10.0), g.constant(100.0));
    /// let y10 = g.binary(BinaryOp::Mul, y, ten);
    /// let z100 = g.binary(BinaryOp::Mul, z, hundred);
    /// let s = g.binary(BinaryOp::Add, x, y10);
    /// let s = g.binary(BinaryOp::Add, s, z100);
    /// let f = JitFunction::new(&g.tape(s))?;
    /// f.compile_boxes()?;
    ///
    /// // A 3 x 2 x 2 box written into rows of 4 and layers of 8 floats.
    /// let mut out = vec![-1.0; 16];
    /// f.eval_box(&[1.0, 2.0, 3.0], &[0.0, 1.0], &[0.0, 1.0], &mut out, [4, 8]);
    /// assert_eq!(&out[..8], &[1.0, 2.0, 3.0, -1.0, 11.0, 12.0, 13.0, -1.0]);
    /// assert_eq!(out[12], 111.0);
    /// # Ok::<(), flock_compiler::jit::JitError>(())
    /// ```
    ///
    /// # Panics
    /// If `out` is too short for the last point, `(zs.len() - 1) * strides[1] + (ys.len() -
    /// 1) * strides[0] + xs.len()`.
    pub fn eval_box(
        &self,
        xs: &[f32],
        ys: &[f32],
        zs: &[f32],
        out: &mut [f32],
        strides: [usize; 2],
    ) {
        let (nx, ny, nz) = (xs.len(), ys.len(), zs.len());
        if nx == 0 || ny == 0 || nz == 0 {
            return;
        }
        let needed = (nz - 1)
            .checked_mul(strides[1])
            .and_then(|a| {
                (ny - 1)
                    .checked_mul(strides[0])
                    .and_then(|b| a.checked_add(b))
            })
            .and_then(|a| a.checked_add(nx));
        assert!(
            needed.is_some_and(|n| n <= out.len()),
            "eval_box: {nx} x {ny} x {nz} points with strides {strides:?} do not fit in {} outputs",
            out.len()
        );
        let Some(Ok(k)) = self.boxes.get() else {
            const CHUNK: usize = 256;
            let mut row_y = [0.0f32; CHUNK];
            let mut row_z = [0.0f32; CHUNK];
            for (kz, &z) in zs.iter().enumerate() {
                for (jy, &y) in ys.iter().enumerate() {
                    let start = kz * strides[1] + jy * strides[0];
                    let row = &mut out[start..start + nx];
                    for (x, o) in xs.chunks(CHUNK).zip(row.chunks_mut(CHUNK)) {
                        let m = x.len();
                        row_y[..m].fill(y);
                        row_z[..m].fill(z);
                        self.eval_batch(x, &row_y[..m], &row_z[..m], o);
                    }
                }
            }
            return;
        };
        // SAFETY: the kernel reads `nx`, `ny` and `nz` floats from the three input slices and
        // writes only at `k * strides[1] + j * strides[0] + i` for `i < nx`, `j < ny`,
        // `k < nz`, all below `out.len()` (checked above); `out` does not alias the inputs.
        unsafe {
            k.grid_box.call(
                xs.as_ptr(),
                nx,
                ys.as_ptr(),
                ny,
                zs.as_ptr(),
                nz,
                out.as_mut_ptr(),
                strides[0],
                strides[1],
                0.0,
            )
        }
    }

    /// The value and gradient `[d/dx, d/dy, d/dz]` at one point at time 0, by forward-mode
    /// differentiation with the rules of [`Tape::eval_grad`].
    pub fn eval_grad(&self, x: f32, y: f32, z: f32) -> (f32, [f32; 3]) {
        self.eval_grad_t(x, y, z, 0.0)
    }

    /// The value and the spatial gradient at one point at time `t_s` (see
    /// [`Tape::eval_grad_t`]).
    pub fn eval_grad_t(&self, x: f32, y: f32, z: f32, t_s: f32) -> (f32, [f32; 3]) {
        let Ok(g) = self.gradients() else {
            let (v, d) = self
                .tape
                .eval_grad_t([x, y, z].map(f64::from), f64::from(t_s));
            return (v as f32, d.map(|d| d as f32));
        };
        // One vector of duals with the point in every lane: the work of a dedicated scalar
        // kernel, and one kernel less to compile.
        let (xs, ys, zs) = ([x; GRAD_STEP], [y; GRAD_STEP], [z; GRAD_STEP]);
        let mut o = [[0.0f32; GRAD_STEP]; 4];
        let [v, dx, dy, dz] = &mut o;
        // SAFETY: the kernel reads `GRAD_STEP` floats from each input array and writes as many
        // to each of the four distinct output arrays.
        unsafe {
            g.grad_batch.call(
                xs.as_ptr(),
                ys.as_ptr(),
                zs.as_ptr(),
                v.as_mut_ptr(),
                dx.as_mut_ptr(),
                dy.as_mut_ptr(),
                dz.as_mut_ptr(),
                GRAD_STEP,
                t_s,
            )
        }
        (v[0], [dx[0], dy[0], dz[0]])
    }

    /// Values and gradients of many points at time 0: `out[i]` and `(grad[0][i],
    /// grad[1][i], grad[2][i])` at `(xs[i], ys[i], zs[i])`.
    ///
    /// # Panics
    /// If the slices do not all have the same length.
    pub fn eval_grad_batch(
        &self,
        xs: &[f32],
        ys: &[f32],
        zs: &[f32],
        out: &mut [f32],
        grad: [&mut [f32]; 3],
    ) {
        self.eval_grad_batch_t(xs, ys, zs, 0.0, out, grad)
    }

    /// [`JitFunction::eval_grad_batch`] at time `t_s`; the gradients are spatial.
    ///
    /// # Panics
    /// If the slices do not all have the same length.
    pub fn eval_grad_batch_t(
        &self,
        xs: &[f32],
        ys: &[f32],
        zs: &[f32],
        t_s: f32,
        out: &mut [f32],
        grad: [&mut [f32]; 3],
    ) {
        let n = out.len();
        let [dx, dy, dz] = grad;
        assert!(
            [xs.len(), ys.len(), zs.len(), dx.len(), dy.len(), dz.len()]
                .iter()
                .all(|&l| l == n),
            "eval_grad_batch: all slices must have the length of `out` ({n})"
        );
        let Ok(g) = self.gradients() else {
            for i in 0..n {
                let (v, d) = self
                    .tape
                    .eval_grad_t([xs[i], ys[i], zs[i]].map(f64::from), f64::from(t_s));
                out[i] = v as f32;
                [dx[i], dy[i], dz[i]] = d.map(|d| d as f32);
            }
            return;
        };
        let main = n - n % GRAD_STEP;
        // SAFETY: the kernel reads `main <= n` floats from each input and writes as many to
        // each output; the outputs are distinct `&mut` slices, so nothing aliases.
        unsafe {
            g.grad_batch.call(
                xs.as_ptr(),
                ys.as_ptr(),
                zs.as_ptr(),
                out.as_mut_ptr(),
                dx.as_mut_ptr(),
                dy.as_mut_ptr(),
                dz.as_mut_ptr(),
                main,
                t_s,
            )
        }
        if main < n {
            // The last `n % GRAD_STEP` points, padded to one step.
            let rest = n - main;
            let mut inp = [[0.0f32; GRAD_STEP]; 3];
            for (b, src) in inp.iter_mut().zip([xs, ys, zs]) {
                b[..rest].copy_from_slice(&src[main..]);
            }
            let mut o = [[0.0f32; GRAD_STEP]; 4];
            let [ov, ox, oy, oz] = &mut o;
            // SAFETY: as above, on local arrays of exactly `GRAD_STEP` floats.
            unsafe {
                g.grad_batch.call(
                    inp[0].as_ptr(),
                    inp[1].as_ptr(),
                    inp[2].as_ptr(),
                    ov.as_mut_ptr(),
                    ox.as_mut_ptr(),
                    oy.as_mut_ptr(),
                    oz.as_mut_ptr(),
                    GRAD_STEP,
                    t_s,
                )
            }
            for (dst, src) in [out, dx, dy, dz].into_iter().zip(&o) {
                dst[main..].copy_from_slice(&src[..rest]);
            }
        }
    }

    /// The value and gradient at one point at time 0 in `f64`, for optimisers
    /// (transcendentals call `libm`, like the interpreter).
    pub fn eval_grad_f64(&self, p: [f64; 3]) -> (f64, [f64; 3]) {
        self.eval_grad_f64_t(p, 0.0)
    }

    /// [`JitFunction::eval_grad_f64`] at time `t_s`; the gradient is spatial.
    pub fn eval_grad_f64_t(&self, p: [f64; 3], t_s: f64) -> (f64, [f64; 3]) {
        let Ok(k) = self.gradients() else {
            return self.tape.eval_grad_t(p, t_s);
        };
        let mut g = [0.0f64; 3];
        // SAFETY: the kernel writes three doubles to the pointer, which `g` provides, and
        // calls only the pure `libm` wrappers of this module.
        let v = unsafe { k.grad_f64.call(p[0], p[1], p[2], g.as_mut_ptr(), t_s) };
        (v, g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ir::{Axis, BinaryOp, TapeOp, UnaryOp};

    #[test]
    fn gradient_kernels_are_compiled_on_first_use() {
        let tape = Tape {
            ops: vec![TapeOp::Input(Axis::X), TapeOp::Unary(UnaryOp::Sin, 0)],
        };
        let f = JitFunction::new(&tape).expect("compiles");
        assert!(f.gradients.get().is_none());
        assert!((f.eval(0.5, 0.0, 0.0) - 0.5f32.sin()).abs() < 1e-7);
        assert!(
            f.gradients.get().is_none(),
            "values need no gradient kernels"
        );
        let (v, g) = f.eval_grad(0.5, 0.0, 0.0);
        assert!(f.gradients.get().is_some_and(|g| g.is_ok()));
        assert!((v - 0.5f32.sin()).abs() < 1e-7 && (g[0] - 0.5f32.cos()).abs() < 1e-6);
        assert_eq!(f.compile_gradients(), Ok(()));
        let (v, g) = f.eval_grad_f64([0.5, 0.0, 0.0]);
        assert!((v - 0.5f64.sin()).abs() < 1e-15 && (g[0] - 0.5f64.cos()).abs() < 1e-15);
    }

    /// Gradient kernels asked for ahead are compiled by the background thread.
    #[test]
    fn gradients_prepared_in_the_background() {
        let tape = Tape {
            ops: vec![TapeOp::Input(Axis::Y), TapeOp::Unary(UnaryOp::Square, 0)],
        };
        let f = JitFunction::new(&tape).expect("compiles");
        f.prepare_gradients();
        let start = std::time::Instant::now();
        while f.gradients.get().is_none() && start.elapsed().as_secs() < 60 {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        assert!(f.gradients.get().is_some_and(|g| g.is_ok()), "not compiled");
        assert_eq!(f.eval_grad(0.0, 3.0, 0.0), (9.0, [0.0, 6.0, 0.0]));
        f.prepare_gradients(); // a second request is a no-op
    }

    /// The tiers agree bit for bit, and the optimised one arrives.
    #[test]
    fn tiers_agree() {
        // sin(x) * y - min(z, 0.5): transcendental, select and arithmetic paths.
        let tape = Tape {
            ops: vec![
                TapeOp::Input(Axis::X),
                TapeOp::Unary(UnaryOp::Sin, 0),
                TapeOp::Input(Axis::Y),
                TapeOp::Binary(BinaryOp::Mul, 1, 2),
                TapeOp::Input(Axis::Z),
                TapeOp::Const(0.5),
                TapeOp::Binary(BinaryOp::Min, 4, 5),
                TapeOp::Binary(BinaryOp::Sub, 3, 6),
            ],
        };
        let quick = JitFunction::with_tiers(&tape, Tiers::QuickOnly).expect("compiles");
        let both = JitFunction::with_tiers(&tape, Tiers::Blocking).expect("compiles");
        assert!(!quick.is_optimized());
        assert!(both.is_optimized());
        assert_eq!(quick.wait_optimized(), Ok(()));
        let n = 103; // not a multiple of either step
        let xs: Vec<f32> = (0..n).map(|i| i as f32 * 0.37 - 19.0).collect();
        let ys: Vec<f32> = (0..n).map(|i| (i as f32 * 0.11).cos()).collect();
        let zs: Vec<f32> = (0..n).map(|i| i as f32 * 0.013 - 0.6).collect();
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        quick.eval_batch(&xs, &ys, &zs, &mut a);
        both.eval_batch(&xs, &ys, &zs, &mut b);
        for i in 0..n {
            assert_eq!(a[i].to_bits(), b[i].to_bits(), "point {i}");
            let s = (
                quick.eval(xs[i], ys[i], zs[i]),
                both.eval(xs[i], ys[i], zs[i]),
            );
            assert_eq!(
                (s.0.to_bits(), s.1.to_bits()),
                (a[i].to_bits(), a[i].to_bits())
            );
        }
        let background = JitFunction::new(&tape).expect("compiles");
        assert_eq!(background.wait_optimized(), Ok(()));
        assert!(background.is_optimized());
        assert_eq!(background.eval(1.0, 2.0, 3.0), both.eval(1.0, 2.0, 3.0));
    }

    /// A function dropped before the background compiler reaches it does not hold it up.
    #[test]
    fn dropped_functions_are_skipped() {
        let tape = Tape {
            ops: vec![TapeOp::Input(Axis::X), TapeOp::Unary(UnaryOp::Sin, 0)],
        };
        for _ in 0..50 {
            drop(JitFunction::new(&tape).expect("compiles"));
        }
        let f = JitFunction::new(&tape).expect("compiles");
        assert_eq!(f.wait_optimized(), Ok(()));
    }

    /// Where the page holding `addr` is mapped, as `/proc/self/maps` says (`r-xp` ...).
    #[cfg(target_os = "linux")]
    fn page_permissions(addr: usize) -> String {
        let maps = std::fs::read_to_string("/proc/self/maps").expect("/proc/self/maps");
        maps.lines()
            .find_map(|line| {
                let (range, rest) = line.split_once(' ')?;
                let (lo, hi) = range.split_once('-')?;
                let (lo, hi) = (
                    usize::from_str_radix(lo, 16).ok()?,
                    usize::from_str_radix(hi, 16).ok()?,
                );
                (lo <= addr && addr < hi).then(|| rest[..4].to_string())
            })
            .expect("the code is mapped")
    }

    /// W^X: the pages holding the generated code of both tiers are executable and not
    /// writable.
    #[test]
    #[cfg(target_os = "linux")]
    fn code_pages_are_not_writable() {
        let tape = Tape {
            ops: vec![TapeOp::Input(Axis::X), TapeOp::Unary(UnaryOp::Sin, 0)],
        };
        let f = JitFunction::with_tiers(&tape, Tiers::Blocking).expect("compiles");
        let optimized = f.optimized_kernels().expect("compiled");
        for addr in [
            f.quick.batch.address(),
            optimized.scalar.address(),
            optimized.batch.address(),
        ] {
            let perms = page_permissions(addr);
            assert!(perms.starts_with("r-x"), "code mapped {perms}");
        }
        assert!((f.eval(1.0, 0.0, 0.0) - 1f32.sin()).abs() < 1e-7);
    }
}
