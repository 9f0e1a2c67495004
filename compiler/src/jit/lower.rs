//! Lowering a [`Tape`] to Cranelift IR.
//!
//! One generic emitter, [`Emit`], produces the same arithmetic for `f32x4` (every `f32`
//! kernel: single points run in one lane, so they match the batch kernels bit for bit) and
//! `f64` (the optimiser's gradient kernel, scalar). Scalar `f32` also works but is unused. The tape is emitted op by op; in unrolled loops each op is emitted for every vector
//! in flight before the next op, because Cranelift does not schedule instructions and the
//! interleaving is what keeps several independent dependency chains in the pipeline.

use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::types::{F32, F32X4, F64, I8, I32, I32X4, I64};
use cranelift_codegen::ir::{
    AbiParam, BlockArg, ConstantData, Function, InstBuilder, MemFlagsData, SigRef, Signature, Type,
    UserFuncName, Value,
};
use cranelift_codegen::isa::TargetFrontendConfig;
use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};

use crate::ir::{Axis, BinaryOp, Tape, TapeOp, UnaryOp};

/// Code-generation choices that depend on the target.
#[derive(Clone, Copy)]
pub(crate) struct Target {
    /// Calling convention and pointer width.
    pub frontend: TargetFrontendConfig,
    /// Whether fused multiply-add is a native instruction (otherwise Cranelift would make a
    /// libcall per lane, so polynomials use `fmul` + `fadd`).
    pub fma: bool,
    /// Vectors of four lanes in flight per iteration of the batch loop.
    pub unroll: usize,
}

impl Target {
    fn ptr(&self) -> Type {
        self.frontend.pointer_type()
    }
}

/// Vectors of dual numbers in flight per iteration of the gradient batch loop. Measured: two
/// are no faster than one on the benchmark shapes (a dual op is already four independent
/// chains), and cost twice the code.
pub(crate) const GRAD_UNROLL: usize = 1;

/// Addresses of the `f64` math functions the `f64` kernel calls (JIT only).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Libm {
    pub sin: usize,
    pub cos: usize,
    pub tan: usize,
    pub asin: usize,
    pub acos: usize,
    pub atan: usize,
    pub exp: usize,
    pub ln: usize,
    pub atan2: usize,
    pub pow: usize,
}

/// Loads and stores of the kernels: user buffers, so they may trap; unaligned.
fn mem() -> MemFlagsData {
    MemFlagsData::new()
}

/// A comparison result: an `i8` for scalars, an all-ones/all-zeros `i32x4` for vectors.
#[derive(Clone, Copy)]
pub(crate) struct Mask(pub Value);

/// One partial derivative, with the structurally known cases kept symbolic so that no code is
/// emitted for them: most of a shape's early operations depend on one or two coordinates
/// only. The rules for what is structurally zero are those of [`Tape::eval_grad`].
#[derive(Clone, Copy)]
pub(crate) enum Partial {
    /// Exactly zero: the slot does not depend on this coordinate.
    Zero,
    /// Exactly one (an input's derivative with respect to itself).
    One,
    /// Computed.
    Of(Value),
}

/// A value with its derivatives with respect to x, y and z.
#[derive(Clone, Copy)]
pub(crate) struct Dual {
    pub v: Value,
    pub d: [Partial; 3],
}

/// Emits arithmetic on one lane type into a function under construction.
pub(crate) struct Emit<'a, 'b> {
    pub b: &'a mut FunctionBuilder<'b>,
    /// `F32`, `F32X4` or `F64`.
    pub ty: Type,
    pub fma: bool,
    /// Present only for `F64`: transcendental functions are calls into `libm`, so the `f64`
    /// kernel agrees with the interpreter to the last bit on them.
    pub libm: Option<(Libm, SigRef, SigRef)>,
    pub ptr: Type,
    /// The time `t` in every lane, defined in the entry block: the kernel's time argument.
    /// `None` in a kernel without one, which evaluates a dynamic tape at time 0.
    pub time: Option<Value>,
}

impl Emit<'_, '_> {
    pub fn is_vector(&self) -> bool {
        self.ty.is_vector()
    }

    /// The value of an input: a coordinate of `p`, or the time.
    fn input(&mut self, axis: Axis, p: &[Value; 3]) -> Value {
        match axis.coordinate() {
            Some(i) => p[i],
            None => self.time_value(),
        }
    }

    /// The time: the kernel's argument, or 0 in a kernel without one.
    fn time_value(&mut self) -> Value {
        match self.time {
            Some(t) => t,
            None => self.c(0.0),
        }
    }

    /// The integer type of the same shape (`I32` or `I32X4`; `I64` for `F64`).
    pub fn int_ty(&self) -> Type {
        match self.ty {
            F32X4 => I32X4,
            F64 => I64,
            _ => I32,
        }
    }

    /// A constant of the lane type.
    pub fn c(&mut self, v: f64) -> Value {
        match self.ty {
            F32 => self.b.ins().f32const(v as f32),
            F64 => self.b.ins().f64const(v),
            _ => {
                let bits = (v as f32).to_bits().to_le_bytes();
                let bytes: Vec<u8> = bits.iter().copied().cycle().take(16).collect();
                let handle = self.b.func.dfg.constants.insert(ConstantData::from(bytes));
                self.b.ins().vconst(F32X4, handle)
            }
        }
    }

    /// An integer constant of the integer type of the same shape.
    pub fn ic(&mut self, v: i64) -> Value {
        match self.ty {
            F32X4 => {
                let bytes: Vec<u8> = (v as i32)
                    .to_le_bytes()
                    .iter()
                    .copied()
                    .cycle()
                    .take(16)
                    .collect();
                let handle = self.b.func.dfg.constants.insert(ConstantData::from(bytes));
                self.b.ins().vconst(I32X4, handle)
            }
            F64 => self.b.ins().iconst(I64, v),
            _ => self.b.ins().iconst(I32, v),
        }
    }

    pub fn add(&mut self, a: Value, b: Value) -> Value {
        self.b.ins().fadd(a, b)
    }
    pub fn sub(&mut self, a: Value, b: Value) -> Value {
        self.b.ins().fsub(a, b)
    }
    pub fn mul(&mut self, a: Value, b: Value) -> Value {
        self.b.ins().fmul(a, b)
    }
    pub fn div(&mut self, a: Value, b: Value) -> Value {
        self.b.ins().fdiv(a, b)
    }
    pub fn neg(&mut self, a: Value) -> Value {
        self.b.ins().fneg(a)
    }
    pub fn abs(&mut self, a: Value) -> Value {
        self.b.ins().fabs(a)
    }
    pub fn sqrt(&mut self, a: Value) -> Value {
        self.b.ins().sqrt(a)
    }
    pub fn floor(&mut self, a: Value) -> Value {
        self.b.ins().floor(a)
    }
    /// NaN-propagating minimum. On vectors: `a < b ? a : b`, which Cranelift matches to one
    /// `minps`, with the lanes where either operand is NaN set to all ones (a NaN). Three
    /// instructions instead of the nine of `fmin`, whose extra work orders `-0 < +0`; the IR
    /// does not order zeros either (`min(0, -0)` is its first operand), so either zero may come
    /// out. Scalars (the `f64` kernel) use `fmin`, which propagates NaN too.
    pub fn min(&mut self, a: Value, b: Value) -> Value {
        if !self.is_vector() {
            return self.b.ins().fmin(a, b);
        }
        let lt = self.cmp(FloatCC::LessThan, a, b);
        let r = self.sel(lt, a, b);
        self.or_nan(r, a, b)
    }

    /// NaN-propagating maximum: `b < a ? a : b` (one `maxps`) with NaN lanes forced; see
    /// [`Emit::min`].
    pub fn max(&mut self, a: Value, b: Value) -> Value {
        if !self.is_vector() {
            return self.b.ins().fmax(a, b);
        }
        let lt = self.cmp(FloatCC::LessThan, b, a);
        let r = self.sel(lt, a, b);
        self.or_nan(r, a, b)
    }

    /// `r`, or all ones (a NaN) in the lanes where `a` or `b` is NaN.
    fn or_nan(&mut self, r: Value, a: Value, b: Value) -> Value {
        let un = self.cmp(FloatCC::Unordered, a, b);
        let un = self.b.ins().bitcast(self.ty, mem(), un.0);
        self.b.ins().bor(r, un)
    }

    /// `a * b + c`, fused where the target has the instruction (used in polynomials only; the
    /// tape's own `mul` and `add` are never fused, to stay close to the interpreter).
    pub fn mul_add(&mut self, a: Value, b: Value, c: Value) -> Value {
        if self.fma {
            self.b.ins().fma(a, b, c)
        } else {
            let p = self.b.ins().fmul(a, b);
            self.b.ins().fadd(p, c)
        }
    }

    /// Horner evaluation of `coeffs[0] * x^(n-1) + ... + coeffs[n-1]`.
    pub fn poly(&mut self, x: Value, coeffs: &[f64]) -> Value {
        let mut acc = self.c(coeffs[0]);
        for &k in &coeffs[1..] {
            let k = self.c(k);
            acc = self.mul_add(acc, x, k);
        }
        acc
    }

    pub fn cmp(&mut self, cc: FloatCC, a: Value, b: Value) -> Mask {
        Mask(self.b.ins().fcmp(cc, a, b))
    }

    /// Compares integers of the shape's integer type.
    pub fn icmp(&mut self, cc: IntCC, a: Value, b: Value) -> Mask {
        Mask(self.b.ins().icmp(cc, a, b))
    }

    pub fn and_m(&mut self, a: Mask, b: Mask) -> Mask {
        Mask(self.b.ins().band(a.0, b.0))
    }
    pub fn or_m(&mut self, a: Mask, b: Mask) -> Mask {
        Mask(self.b.ins().bor(a.0, b.0))
    }
    pub fn not_m(&mut self, a: Mask) -> Mask {
        if self.is_vector() {
            Mask(self.b.ins().bnot(a.0))
        } else {
            debug_assert_eq!(self.b.func.dfg.value_type(a.0), I8);
            Mask(self.b.ins().bxor_imm_u(a.0, 1))
        }
    }

    /// `m ? a : b`, lane by lane.
    pub fn sel(&mut self, m: Mask, a: Value, b: Value) -> Value {
        if self.is_vector() {
            let ty = self.b.func.dfg.value_type(a);
            let m = if ty == I32X4 {
                m.0
            } else {
                self.b.ins().bitcast(ty, mem(), m.0)
            };
            self.b.ins().bitselect(m, a, b)
        } else {
            self.b.ins().select(m.0, a, b)
        }
    }

    /// 1.0 where the mask is set, else 0.0.
    pub fn mask_to_float(&mut self, m: Mask) -> Value {
        let (one, zero) = (self.c(1.0), self.c(0.0));
        self.sel(m, one, zero)
    }

    pub fn bits_of(&mut self, a: Value) -> Value {
        let ty = self.int_ty();
        self.b.ins().bitcast(ty, mem(), a)
    }
    pub fn float_of_bits(&mut self, a: Value) -> Value {
        self.b.ins().bitcast(self.ty, mem(), a)
    }

    /// The sign bit of `a` as an integer (`0x8000_0000` or 0), for `f32` lanes.
    pub fn sign_bits(&mut self, a: Value) -> Value {
        let bits = self.bits_of(a);
        let m = self.ic(i64::from(i32::MIN));
        self.b.ins().band(bits, m)
    }

    /// `a` with its sign bit flipped where `sign` (an integer from [`Emit::sign_bits`]) is set.
    pub fn xor_sign(&mut self, a: Value, sign: Value) -> Value {
        let bits = self.bits_of(a);
        let x = self.b.ins().bxor(bits, sign);
        self.float_of_bits(x)
    }

    /// Calls `f64` `libm` function at `addr` (one or two arguments).
    fn call_libm(&mut self, addr: usize, args: &[Value]) -> Value {
        let Some((_, sig1, sig2)) = self.libm else {
            unreachable!("libm calls are only emitted for the f64 kernel")
        };
        let sig = if args.len() == 1 { sig1 } else { sig2 };
        let callee = self.b.ins().iconst(self.ptr, addr as i64);
        let call = self.b.ins().call_indirect(sig, callee, args);
        self.b.inst_results(call)[0]
    }

    fn libm(&self) -> Option<Libm> {
        self.libm.map(|(l, _, _)| l)
    }

    /// The value of a unary operation.
    pub fn unary(&mut self, op: UnaryOp, a: Value) -> Value {
        if let Some(l) = self.libm() {
            let addr = match op {
                UnaryOp::Sin => Some(l.sin),
                UnaryOp::Cos => Some(l.cos),
                UnaryOp::Tan => Some(l.tan),
                UnaryOp::Asin => Some(l.asin),
                UnaryOp::Acos => Some(l.acos),
                UnaryOp::Atan => Some(l.atan),
                UnaryOp::Exp => Some(l.exp),
                UnaryOp::Ln => Some(l.ln),
                _ => None,
            };
            if let Some(addr) = addr {
                return self.call_libm(addr, &[a]);
            }
        }
        match op {
            UnaryOp::Neg => self.neg(a),
            UnaryOp::Abs => self.abs(a),
            UnaryOp::Sqrt => self.sqrt(a),
            UnaryOp::Square => self.mul(a, a),
            UnaryOp::Sin => self.sin_cos(a).0,
            UnaryOp::Cos => self.sin_cos(a).1,
            UnaryOp::Tan => self.tan(a),
            UnaryOp::Asin => self.asin(a),
            UnaryOp::Acos => self.acos(a),
            UnaryOp::Atan => self.atan(a),
            UnaryOp::Exp => self.exp(a),
            UnaryOp::Ln => self.ln(a),
            UnaryOp::Floor => self.floor(a),
            UnaryOp::Ceil => self.b.ins().ceil(a),
            UnaryOp::Round => self.b.ins().nearest(a),
            UnaryOp::Sign => {
                // 1 above zero, -1 below, and `a - a` otherwise: +0 for either zero, NaN for NaN.
                let zero = self.c(0.0);
                let (one, minus_one) = (self.c(1.0), self.c(-1.0));
                let rest = self.sub(a, a);
                let lt = self.cmp(FloatCC::LessThan, a, zero);
                let r = self.sel(lt, minus_one, rest);
                let gt = self.cmp(FloatCC::GreaterThan, a, zero);
                self.sel(gt, one, r)
            }
            UnaryOp::Not => {
                let zero = self.c(0.0);
                let m = self.cmp(FloatCC::Equal, a, zero);
                self.mask_to_float(m)
            }
        }
    }

    /// The value of a binary operation.
    pub fn binary(&mut self, op: BinaryOp, a: Value, b: Value) -> Value {
        match op {
            BinaryOp::Add => self.add(a, b),
            BinaryOp::Sub => self.sub(a, b),
            BinaryOp::Mul => self.mul(a, b),
            BinaryOp::Div => self.div(a, b),
            BinaryOp::Min => self.min(a, b),
            BinaryOp::Max => self.max(a, b),
            BinaryOp::Atan2 => match self.libm() {
                Some(l) => self.call_libm(l.atan2, &[a, b]),
                None => self.atan2(a, b),
            },
            BinaryOp::Pow => match self.libm() {
                Some(l) => self.call_libm(l.pow, &[a, b]),
                None => self.pow(a, b).0,
            },
            BinaryOp::Mod => {
                // a - b * floor(a / b), NaN when b == 0
                let q = self.div(a, b);
                let q = self.floor(q);
                let bq = self.mul(b, q);
                let r = self.sub(a, bq);
                let zero = self.c(0.0);
                let nan = self.c(f64::NAN);
                let z = self.cmp(FloatCC::Equal, b, zero);
                self.sel(z, nan, r)
            }
            BinaryOp::Lt => self.cmp_value(FloatCC::LessThan, a, b),
            BinaryOp::Le => self.cmp_value(FloatCC::LessThanOrEqual, a, b),
            BinaryOp::Eq => self.cmp_value(FloatCC::Equal, a, b),
            // `NotEqual` is "unordered or not equal": true for NaN, like Rust's `!=`.
            BinaryOp::Ne => self.cmp_value(FloatCC::NotEqual, a, b),
            BinaryOp::And | BinaryOp::Or => {
                let zero = self.c(0.0);
                let ma = self.cmp(FloatCC::NotEqual, a, zero);
                let mb = self.cmp(FloatCC::NotEqual, b, zero);
                let m = if op == BinaryOp::And {
                    self.and_m(ma, mb)
                } else {
                    self.or_m(ma, mb)
                };
                self.mask_to_float(m)
            }
        }
    }

    /// A binary operation of the tape, given its operands' slots: `min`/`max` with a constant
    /// operand need no NaN fix-up on vectors, because `minps`/`maxps` return their second
    /// operand when either is NaN, so putting the (never NaN) constant first propagates the
    /// other's NaN in one instruction.
    fn binary_in(&mut self, tape: &Tape, op: BinaryOp, a: (u32, Value), b: (u32, Value)) -> Value {
        let is_const = |s: u32| matches!(tape.ops[s as usize], TapeOp::Const(c) if !c.is_nan());
        if self.is_vector() && matches!(op, BinaryOp::Min | BinaryOp::Max) {
            let (c, v) = match (is_const(a.0), is_const(b.0)) {
                (true, _) => (a.1, b.1),
                (_, true) => (b.1, a.1),
                _ => return self.binary(op, a.1, b.1),
            };
            // min: c < v ? c : v (minps c, v); max: v < c ? c : v (maxps c, v)
            let m = if op == BinaryOp::Min {
                self.cmp(FloatCC::LessThan, c, v)
            } else {
                self.cmp(FloatCC::LessThan, v, c)
            };
            return self.sel(m, c, v);
        }
        self.binary(op, a.1, b.1)
    }

    fn cmp_value(&mut self, cc: FloatCC, a: Value, b: Value) -> Value {
        let m = self.cmp(cc, a, b);
        self.mask_to_float(m)
    }

    /// `c != 0 ? a : b`.
    pub fn select(&mut self, c: Value, a: Value, b: Value) -> Value {
        let zero = self.c(0.0);
        let m = self.cmp(FloatCC::NotEqual, c, zero);
        self.sel(m, a, b)
    }

    /// A partial as a value (materialising the known ones).
    pub fn partial(&mut self, p: Partial) -> Value {
        match p {
            Partial::Zero => self.c(0.0),
            Partial::One => self.c(1.0),
            Partial::Of(v) => v,
        }
    }

    fn mul_p(&mut self, p: Partial, k: Value) -> Partial {
        match p {
            Partial::Zero => Partial::Zero,
            Partial::One => Partial::Of(k),
            Partial::Of(v) => Partial::Of(self.mul(v, k)),
        }
    }

    fn add_p(&mut self, a: Partial, b: Partial) -> Partial {
        match (a, b) {
            (Partial::Zero, p) | (p, Partial::Zero) => p,
            (a, b) => {
                let (a, b) = (self.partial(a), self.partial(b));
                Partial::Of(self.add(a, b))
            }
        }
    }

    fn sub_p(&mut self, a: Partial, b: Partial) -> Partial {
        match (a, b) {
            (p, Partial::Zero) => p,
            (Partial::Zero, p) => self.neg_p(p),
            (a, b) => {
                let (a, b) = (self.partial(a), self.partial(b));
                Partial::Of(self.sub(a, b))
            }
        }
    }

    fn neg_p(&mut self, p: Partial) -> Partial {
        match p {
            Partial::Zero => Partial::Zero,
            Partial::One => Partial::Of(self.c(-1.0)),
            Partial::Of(v) => Partial::Of(self.neg(v)),
        }
    }

    /// `m ? a : b`; against a structural zero, one bitwise `and` on vectors.
    fn sel_p(&mut self, m: Mask, a: Partial, b: Partial) -> Partial {
        match (a, b) {
            (Partial::Zero, Partial::Zero) => Partial::Zero,
            (a, Partial::Zero) if self.is_vector() => {
                let a = self.partial(a);
                let m = self.b.ins().bitcast(F32X4, mem(), m.0);
                Partial::Of(self.b.ins().band(a, m))
            }
            (Partial::Zero, b) if self.is_vector() => {
                let b = self.partial(b);
                let m = self.b.ins().bitcast(F32X4, mem(), m.0);
                Partial::Of(self.b.ins().band_not(b, m))
            }
            (a, b) => {
                let (a, b) = (self.partial(a), self.partial(b));
                Partial::Of(self.sel(m, a, b))
            }
        }
    }

    fn scale(&mut self, d: [Partial; 3], k: Value) -> [Partial; 3] {
        d.map(|p| self.mul_p(p, k))
    }

    fn combine(&mut self, a: [Partial; 3], ka: Value, b: [Partial; 3], kb: Value) -> [Partial; 3] {
        let mut out = a;
        for i in 0..3 {
            let x = self.mul_p(a[i], ka);
            let y = self.mul_p(b[i], kb);
            out[i] = self.add_p(x, y);
        }
        out
    }

    fn sel_d(&mut self, m: Mask, a: [Partial; 3], b: [Partial; 3]) -> [Partial; 3] {
        let mut out = a;
        for i in 0..3 {
            out[i] = self.sel_p(m, a[i], b[i]);
        }
        out
    }

    /// Forward-mode derivative of a unary operation; the rules are those of `Tape::eval_grad`.
    pub fn dual_unary(&mut self, op: UnaryOp, a: Dual) -> Dual {
        let zero = self.c(0.0);
        let one = self.c(1.0);
        let (v, k) = match op {
            UnaryOp::Neg => {
                let v = self.neg(a.v);
                return Dual {
                    v,
                    d: a.d.map(|p| self.neg_p(p)),
                };
            }
            UnaryOp::Abs => {
                let v = self.abs(a.v);
                let m = self.cmp(FloatCC::LessThan, a.v, zero);
                let minus_one = self.c(-1.0);
                (v, self.sel(m, minus_one, one))
            }
            UnaryOp::Sqrt => {
                let v = self.sqrt(a.v);
                let half = self.c(0.5);
                let k = self.div(half, v);
                let m = self.cmp(FloatCC::GreaterThan, v, zero);
                (v, self.sel(m, k, zero))
            }
            UnaryOp::Square => {
                let v = self.mul(a.v, a.v);
                (v, self.add(a.v, a.v))
            }
            UnaryOp::Sin | UnaryOp::Cos => {
                let (s, c) = match self.libm() {
                    Some(l) => (self.call_libm(l.sin, &[a.v]), self.call_libm(l.cos, &[a.v])),
                    None => self.sin_cos(a.v),
                };
                if op == UnaryOp::Sin {
                    (s, c)
                } else {
                    (c, self.neg(s))
                }
            }
            UnaryOp::Tan => {
                let v = self.unary(op, a.v);
                let v2 = self.mul(v, v);
                (v, self.add(one, v2))
            }
            UnaryOp::Asin | UnaryOp::Acos => {
                let v = self.unary(op, a.v);
                let a2 = self.mul(a.v, a.v);
                let r = self.sub(one, a2);
                let r = self.sqrt(r);
                let k = self.div(one, r);
                (v, if op == UnaryOp::Asin { k } else { self.neg(k) })
            }
            UnaryOp::Atan => {
                let v = self.unary(op, a.v);
                let a2 = self.mul(a.v, a.v);
                let r = self.add(one, a2);
                (v, self.div(one, r))
            }
            UnaryOp::Exp => {
                let v = self.unary(op, a.v);
                (v, v)
            }
            UnaryOp::Ln => {
                let v = self.unary(op, a.v);
                (v, self.div(one, a.v))
            }
            UnaryOp::Floor | UnaryOp::Ceil | UnaryOp::Round | UnaryOp::Sign | UnaryOp::Not => {
                return Dual {
                    v: self.unary(op, a.v),
                    d: [Partial::Zero; 3],
                };
            }
        };
        Dual {
            v,
            d: self.scale(a.d, k),
        }
    }

    /// Forward-mode derivative of a binary operation; the rules are those of `Tape::eval_grad`.
    pub fn dual_binary(&mut self, op: BinaryOp, a: Dual, b: Dual) -> Dual {
        let one = self.c(1.0);
        let zero = self.c(0.0);
        match op {
            BinaryOp::Add | BinaryOp::Sub => {
                let v = self.binary(op, a.v, b.v);
                let d = [0, 1, 2].map(|i| {
                    if op == BinaryOp::Add {
                        self.add_p(a.d[i], b.d[i])
                    } else {
                        self.sub_p(a.d[i], b.d[i])
                    }
                });
                Dual { v, d }
            }
            BinaryOp::Mul => {
                let v = self.mul(a.v, b.v);
                Dual {
                    v,
                    d: self.combine(a.d, b.v, b.d, a.v),
                }
            }
            BinaryOp::Div => {
                let v = self.div(a.v, b.v);
                let ka = self.div(one, b.v);
                let b2 = self.mul(b.v, b.v);
                let na = self.neg(a.v);
                let kb = self.div(na, b2);
                Dual {
                    v,
                    d: self.combine(a.d, ka, b.d, kb),
                }
            }
            BinaryOp::Min | BinaryOp::Max => {
                let v = self.binary(op, a.v, b.v);
                let cc = if op == BinaryOp::Min {
                    FloatCC::LessThanOrEqual
                } else {
                    FloatCC::GreaterThanOrEqual
                };
                let m = self.cmp(cc, a.v, b.v);
                Dual {
                    v,
                    d: self.sel_d(m, a.d, b.d),
                }
            }
            BinaryOp::Atan2 => {
                let v = self.binary(op, a.v, b.v);
                let a2 = self.mul(a.v, a.v);
                let b2 = self.mul(b.v, b.v);
                let r2 = self.add(a2, b2);
                let ka = self.div(b.v, r2);
                let na = self.neg(a.v);
                let kb = self.div(na, r2);
                let d = self.combine(a.d, ka, b.d, kb);
                let m = self.cmp(FloatCC::GreaterThan, r2, zero);
                let d = self.sel_d(m, d, [Partial::Zero; 3]);
                Dual { v, d }
            }
            BinaryOp::Pow => {
                let (v, ln_a) = match self.libm() {
                    Some(l) => {
                        let v = self.call_libm(l.pow, &[a.v, b.v]);
                        (v, self.call_libm(l.ln, &[a.v]))
                    }
                    None => self.pow(a.v, b.v),
                };
                // d/da = b a^(b-1), taken as 0 at a == 0; d/db = a^b ln a, taken as 0 for a <= 0
                let da = match self.libm() {
                    Some(l) => {
                        let bm1 = self.sub(b.v, one);
                        let p = self.call_libm(l.pow, &[a.v, bm1]);
                        self.mul(b.v, p)
                    }
                    None => {
                        let bv = self.mul(b.v, v);
                        self.div(bv, a.v)
                    }
                };
                let m = self.cmp(FloatCC::NotEqual, a.v, zero);
                let da = self.sel(m, da, zero);
                let db = self.mul(v, ln_a);
                let m = self.cmp(FloatCC::GreaterThan, a.v, zero);
                let db = self.sel(m, db, zero);
                Dual {
                    v,
                    d: self.combine(a.d, da, b.d, db),
                }
            }
            BinaryOp::Mod => {
                let v = self.binary(op, a.v, b.v);
                let q = self.div(a.v, b.v);
                let q = self.floor(q);
                let nq = self.neg(q);
                Dual {
                    v,
                    d: self.combine(a.d, one, b.d, nq),
                }
            }
            BinaryOp::Lt
            | BinaryOp::Le
            | BinaryOp::Eq
            | BinaryOp::Ne
            | BinaryOp::And
            | BinaryOp::Or => Dual {
                v: self.binary(op, a.v, b.v),
                d: [Partial::Zero; 3],
            },
        }
    }

    /// Emits the whole tape on values; `inputs` are x, y, z.
    pub fn tape(&mut self, tape: &Tape, inputs: [Value; 3]) -> Value {
        let mut slots: Vec<Value> = Vec::with_capacity(tape.ops.len());
        for op in &tape.ops {
            let v = match *op {
                TapeOp::Input(axis) => self.input(axis, &inputs),
                TapeOp::Const(c) => self.c(c),
                TapeOp::Unary(op, a) => self.unary(op, slots[a as usize]),
                TapeOp::Binary(op, a, b) => {
                    self.binary_in(tape, op, (a, slots[a as usize]), (b, slots[b as usize]))
                }
                TapeOp::Select(c, a, b) => {
                    self.select(slots[c as usize], slots[a as usize], slots[b as usize])
                }
            };
            slots.push(v);
        }
        match slots.last() {
            Some(&v) => v,
            None => self.c(f64::NAN),
        }
    }

    /// Emits the tape several times, interleaved op by op (see the module docs).
    pub fn tape_interleaved(&mut self, tape: &Tape, inputs: &[[Value; 3]]) -> Vec<Value> {
        self.tape_interleaved_with(tape, inputs, &[])
    }

    /// The instructions that can be computed from the given `inputs` (vectors; `None`: not
    /// available here) and the slots already `known`, computed: what [`Kernel::Box`] hoists
    /// out of its inner loops. Returns `known` with them added. Constants are left out
    /// (`None`): they cost nothing where they are used and would only hold registers.
    pub fn tape_hoisted(
        &mut self,
        tape: &Tape,
        inputs: [Option<Value>; 3],
        known: &[Option<Value>],
    ) -> Vec<Option<Value>> {
        let mut slots: Vec<Option<Value>> = Vec::with_capacity(tape.ops.len());
        let mut consts: Vec<Option<Value>> = vec![None; tape.ops.len()];
        for (i, op) in tape.ops.iter().enumerate() {
            if let Some(&Some(v)) = known.get(i) {
                slots.push(Some(v));
                continue;
            }
            let mut get = |e: &mut Self, a: u32| -> Option<Value> {
                let a = a as usize;
                match tape.ops[a] {
                    TapeOp::Const(c) => Some(*consts[a].get_or_insert_with(|| e.c(c))),
                    _ => slots[a],
                }
            };
            let v = match *op {
                TapeOp::Const(_) => None,
                // The time is the same everywhere in the kernel: known at every level.
                TapeOp::Input(Axis::T) => Some(self.time_value()),
                TapeOp::Input(axis) => axis.coordinate().and_then(|i| inputs[i]),
                TapeOp::Unary(op, a) => get(self, a).map(|va| self.unary(op, va)),
                TapeOp::Binary(op, a, b) => match (get(self, a), get(self, b)) {
                    (Some(va), Some(vb)) => Some(self.binary_in(tape, op, (a, va), (b, vb))),
                    _ => None,
                },
                TapeOp::Select(c, a, b) => match (get(self, c), get(self, a), get(self, b)) {
                    (Some(vc), Some(va), Some(vb)) => Some(self.select(vc, va, vb)),
                    _ => None,
                },
            };
            slots.push(v);
        }
        slots
    }

    /// [`Emit::tape_interleaved`], with the slots `known` gives (`Some`) already computed.
    ///
    /// `known[u]` belongs to the `u`-th copy (missing: nothing known); a slot is taken as
    /// known when the first copy knows it, and then every copy must.
    pub fn tape_interleaved_with(
        &mut self,
        tape: &Tape,
        inputs: &[[Value; 3]],
        known: &[Vec<Option<Value>>],
    ) -> Vec<Value> {
        let n = inputs.len();
        let mut slots: Vec<Vec<Value>> = Vec::with_capacity(tape.ops.len());
        for (i, op) in tape.ops.iter().enumerate() {
            let first = known.first().and_then(|k| k.get(i).copied().flatten());
            if first.is_some() {
                let vals = (0..n)
                    .map(|u| {
                        known[u.min(known.len() - 1)][i]
                            .expect("every copy knows the slots the first one knows")
                    })
                    .collect();
                slots.push(vals);
                continue;
            }
            let vals: Vec<Value> = match *op {
                TapeOp::Input(axis) => inputs.iter().map(|p| self.input(axis, p)).collect(),
                TapeOp::Const(c) => {
                    let v = self.c(c);
                    vec![v; n]
                }
                TapeOp::Unary(op, a) => (0..n)
                    .map(|u| self.unary(op, slots[a as usize][u]))
                    .collect(),
                TapeOp::Binary(op, a, b) => (0..n)
                    .map(|u| {
                        let (va, vb) = (slots[a as usize][u], slots[b as usize][u]);
                        self.binary_in(tape, op, (a, va), (b, vb))
                    })
                    .collect(),
                TapeOp::Select(c, a, b) => (0..n)
                    .map(|u| {
                        self.select(
                            slots[c as usize][u],
                            slots[a as usize][u],
                            slots[b as usize][u],
                        )
                    })
                    .collect(),
            };
            slots.push(vals);
        }
        match slots.pop() {
            Some(v) => v,
            None => {
                let v = self.c(f64::NAN);
                vec![v; n]
            }
        }
    }

    /// Emits the tape on dual numbers.
    pub fn tape_dual(&mut self, tape: &Tape, inputs: [Value; 3]) -> Dual {
        let mut duals = self.tape_dual_interleaved(tape, &[inputs]);
        duals.swap_remove(0)
    }

    /// Emits the tape on dual numbers several times, interleaved op by op.
    pub fn tape_dual_interleaved(&mut self, tape: &Tape, inputs: &[[Value; 3]]) -> Vec<Dual> {
        let n = inputs.len();
        let mut slots: Vec<Vec<Dual>> = Vec::with_capacity(tape.ops.len());
        for op in &tape.ops {
            let duals = (0..n)
                .map(|u| match *op {
                    // The gradient is spatial: the time has no partial derivative.
                    TapeOp::Input(axis) => {
                        let mut d = [Partial::Zero; 3];
                        if let Some(i) = axis.coordinate() {
                            d[i] = Partial::One;
                        }
                        Dual {
                            v: self.input(axis, &inputs[u]),
                            d,
                        }
                    }
                    TapeOp::Const(c) => Dual {
                        v: self.c(c),
                        d: [Partial::Zero; 3],
                    },
                    TapeOp::Unary(op, a) => self.dual_unary(op, slots[a as usize][u]),
                    TapeOp::Binary(op, a, b) => {
                        self.dual_binary(op, slots[a as usize][u], slots[b as usize][u])
                    }
                    TapeOp::Select(c, a, b) => {
                        let (c, a, b) = (
                            slots[c as usize][u],
                            slots[a as usize][u],
                            slots[b as usize][u],
                        );
                        let z = self.c(0.0);
                        let m = self.cmp(FloatCC::NotEqual, c.v, z);
                        let v = self.sel(m, a.v, b.v);
                        Dual {
                            v,
                            d: self.sel_d(m, a.d, b.d),
                        }
                    }
                })
                .collect();
            slots.push(duals);
        }
        match slots.pop() {
            Some(d) => d,
            None => {
                let nan = self.c(f64::NAN);
                vec![
                    Dual {
                        v: nan,
                        d: [Partial::Of(nan); 3],
                    };
                    n
                ]
            }
        }
    }
}

/// Vectors per iteration of [`Kernel::Box`]'s loop over x (when the target unrolls at all):
/// more than the batch kernel's, because the work hoisted out of the loop leaves fewer
/// values live in it (measured on the smooth-union + twist benchmark model: 6 vectors
/// 1.1x faster than 4, 8 slower on rows of 48).
pub const BOX_UNROLL: usize = 6;

/// The kernels that can be generated from a tape. Each comes with or without a time argument
/// `t`, appended after the ones listed here (see [`Kernel::signature`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kernel {
    /// `fn(x: f32, y: f32, z: f32) -> f32`
    Scalar,
    /// `fn(xs: *const f32, ys: *const f32, zs: *const f32, out: *mut f32, n: usize)`;
    /// evaluates the first `n - n % step` points (`step` = 4 x unroll)
    BatchSoa,
    /// `fn(xyz: *const f32, out: *mut f32, n: usize)`, points interleaved
    BatchInterleaved,
    /// `fn(xs, nx, ys, ny, zs, nz, out, stride_y, stride_z)`: a box of a grid,
    /// `out[k stride_z + j stride_y + i] = f(xs[i], ys[j], zs[k])`. What depends on z alone is
    /// computed once per layer, what depends on y and z once per row, the rest per point
    /// ([`BOX_UNROLL`] vectors per iteration, see `build_row`).
    Box,
    /// `fn(x: f32, y: f32, z: f32, grad: *mut f32) -> f32` (AOT only; the JIT runs single
    /// points through [`Kernel::GradBatchSoa`])
    Grad,
    /// `fn(xs, ys, zs: *const f32, out, dx, dy, dz: *mut f32, n: usize)`; the first
    /// `n - n % step` points (`step` = 4 x [`GRAD_UNROLL`])
    GradBatchSoa,
    /// `fn(x: f64, y: f64, z: f64, grad: *mut f64) -> f64`
    GradF64,
}

impl Kernel {
    /// The signature of the kernel's function; `timed` appends the time `t` as a last
    /// argument (`f64` for [`Kernel::GradF64`], else `f32`).
    pub fn signature(self, t: &Target, timed: bool) -> Signature {
        let mut sig = Signature::new(t.frontend.default_call_conv);
        let p = AbiParam::new(t.ptr());
        let f = AbiParam::new(F32);
        let d = AbiParam::new(F64);
        let (params, ret): (Vec<AbiParam>, Vec<AbiParam>) = match self {
            Kernel::Scalar => (vec![f; 3], vec![f]),
            Kernel::BatchSoa => (vec![p; 5], vec![]),
            Kernel::BatchInterleaved => (vec![p; 3], vec![]),
            Kernel::Box => (vec![p; 9], vec![]),
            Kernel::Grad => (vec![f, f, f, p], vec![f]),
            Kernel::GradBatchSoa => (vec![p; 8], vec![]),
            Kernel::GradF64 => (vec![d, d, d, p], vec![d]),
        };
        sig.params = params;
        if timed {
            sig.params.push(if self == Kernel::GradF64 { d } else { f });
        }
        sig.returns = ret;
        sig
    }
}

/// Builds the Cranelift function of one kernel. `libm` is needed (only) for [`Kernel::GradF64`].
/// With `timed` the kernel takes the time as a last argument (see [`Kernel::signature`]);
/// without it, a tape that reads the time is evaluated at time 0.
pub(crate) fn build(
    tape: &Tape,
    kernel: Kernel,
    timed: bool,
    t: &Target,
    libm: Option<Libm>,
    name: UserFuncName,
    fctx: &mut FunctionBuilderContext,
) -> Function {
    let mut func = Function::with_name_signature(name, kernel.signature(t, timed));
    let mut b = FunctionBuilder::new(&mut func, fctx);
    let entry = b.create_block();
    b.append_block_params_for_function_params(entry);
    b.switch_to_block(entry);
    let mut params = b.block_params(entry).to_vec();
    let time = if timed { params.pop() } else { None };
    // A tape that does not read the time gets no instruction for it.
    let time = time.filter(|_| tape.reads_time()).map(|t| match kernel {
        Kernel::GradF64 => t,
        _ => b.ins().splat(F32X4, t),
    });
    let ptr = t.ptr();
    match kernel {
        // Single points are computed in lane 0 of a vector (all lanes hold the point): SSE
        // and NEON vector instructions cost the same as their scalar forms, Cranelift lowers
        // scalar float selects (and so min/max) with branches but vector ones with masks, and
        // scalar and batch results are then the same bit for bit.
        Kernel::Scalar => {
            let inputs = [0, 1, 2].map(|k| b.ins().splat(F32X4, params[k]));
            let mut e = emitter(&mut b, t, time);
            let v = e.tape(tape, inputs);
            let v = b.ins().extractlane(v, 0);
            b.ins().return_(&[v]);
        }
        Kernel::Grad => {
            let inputs = [0, 1, 2].map(|k| b.ins().splat(F32X4, params[k]));
            let mut e = emitter(&mut b, t, time);
            let d = e.tape_dual(tape, inputs);
            let grad = d.d.map(|p| e.partial(p));
            for (i, &g) in grad.iter().enumerate() {
                let g = b.ins().extractlane(g, 0);
                b.ins().store(mem(), g, params[3], 4 * i as i32);
            }
            let v = b.ins().extractlane(d.v, 0);
            b.ins().return_(&[v]);
        }
        Kernel::GradF64 => {
            let lm = libm.map(|l| {
                let mut s1 = Signature::new(t.frontend.default_call_conv);
                s1.params.push(AbiParam::new(F64));
                s1.returns.push(AbiParam::new(F64));
                let mut s2 = s1.clone();
                s2.params.push(AbiParam::new(F64));
                (l, b.import_signature(s1), b.import_signature(s2))
            });
            let mut e = Emit {
                b: &mut b,
                ty: F64,
                fma: t.fma,
                libm: lm,
                ptr,
                time,
            };
            let d = e.tape_dual(tape, [params[0], params[1], params[2]]);
            let grad = d.d.map(|p| e.partial(p));
            for (i, &g) in grad.iter().enumerate() {
                b.ins().store(mem(), g, params[3], 8 * i as i32);
            }
            b.ins().return_(&[d.v]);
        }
        Kernel::BatchSoa | Kernel::BatchInterleaved | Kernel::GradBatchSoa => {
            build_loop(&mut b, tape, kernel, t, time, &params);
        }
        Kernel::Box => build_box(&mut b, tape, t, time, &params),
    }
    b.seal_all_blocks();
    b.finalize(t.frontend);
    func
}

/// A counted loop over points: a main loop taking `step` points per iteration with `f32x4`
/// vectors, then (interleaved kernel only) a loop over the remaining `n % step` points, one
/// per iteration.
fn build_loop(
    b: &mut FunctionBuilder,
    tape: &Tape,
    kernel: Kernel,
    t: &Target,
    time: Option<Value>,
    params: &[Value],
) {
    let ptr = t.ptr();
    let n = *params.last().expect("loop kernels take n");
    // Interleaved inputs are gathered lane by lane; more than two vectors of them in flight
    // only spill. Duals are up to four values per slot, independent chains of their own.
    let unroll = match kernel {
        Kernel::GradBatchSoa => GRAD_UNROLL,
        Kernel::BatchInterleaved => t.unroll.clamp(1, 2),
        _ => t.unroll.max(1),
    };
    let step = 4 * unroll as i64;

    let vec_head = b.create_block();
    let vec_body = b.create_block();
    let tail_head = b.create_block();
    let exit = b.create_block();
    b.append_block_param(vec_head, ptr);
    b.append_block_param(tail_head, ptr);

    let zero = b.ins().iconst(ptr, 0);
    b.ins().jump(vec_head, &[BlockArg::Value(zero)]);

    // vec_head(i): if i + step <= n { vec_body } else { tail_head(i) }
    b.switch_to_block(vec_head);
    let i = b.block_params(vec_head)[0];
    let end = b.ins().iadd_imm_s(i, step);
    let fits = b.ins().icmp(IntCC::UnsignedLessThanOrEqual, end, n);
    b.ins()
        .brif(fits, vec_body, &[], tail_head, &[BlockArg::Value(i)]);

    b.switch_to_block(vec_body);
    {
        let mut e = emitter(b, t, time);
        emit_points(&mut e, tape, kernel, params, i, unroll);
    }
    let next = b.ins().iadd_imm_s(i, step);
    b.ins().jump(vec_head, &[BlockArg::Value(next)]);

    // tail_head(i): if i < n { tail_body } else { exit }. The SoA kernels have no tail: the
    // caller pads the last points to a whole step (see `JitFunction::eval_batch`), which saves
    // compiling the tape once more.
    b.switch_to_block(tail_head);
    let i = b.block_params(tail_head)[0];
    if kernel == Kernel::BatchInterleaved {
        let tail_body = b.create_block();
        let more = b.ins().icmp(IntCC::UnsignedLessThan, i, n);
        b.ins().brif(more, tail_body, &[], exit, &[]);
        b.switch_to_block(tail_body);
        {
            let mut e = emitter(b, t, time);
            emit_points(&mut e, tape, kernel, params, i, 0);
        }
        let next = b.ins().iadd_imm_s(i, 1);
        b.ins().jump(tail_head, &[BlockArg::Value(next)]);
    } else {
        b.ins().jump(exit, &[]);
    }

    b.switch_to_block(exit);
    b.ins().return_(&[]);
}

/// The body of [`Kernel::Box`]: loops over z, y and x, with the work hoisted to the
/// outermost loop it does not depend on.
fn build_box(
    b: &mut FunctionBuilder,
    tape: &Tape,
    t: &Target,
    time: Option<Value>,
    params: &[Value],
) {
    let ptr = t.ptr();
    let &[xs, nx, ys, ny, zs, nz, out, stride_y, stride_z] = params else {
        unreachable!("the box kernel takes nine parameters")
    };
    let z_head = b.create_block();
    let z_body = b.create_block();
    let y_head = b.create_block();
    let y_body = b.create_block();
    let y_next = b.create_block();
    let z_next = b.create_block();
    let exit = b.create_block();
    b.append_block_param(z_head, ptr);
    b.append_block_param(y_head, ptr);
    let zero = b.ins().iconst(ptr, 0);
    b.ins().jump(z_head, &[BlockArg::Value(zero)]);

    b.switch_to_block(z_head);
    let k = b.block_params(z_head)[0];
    let more = b.ins().icmp(IntCC::UnsignedLessThan, k, nz);
    b.ins().brif(more, z_body, &[], exit, &[]);

    b.switch_to_block(z_body);
    let z = load_splat(b, zs, k);
    let known_z = emitter(b, t, time).tape_hoisted(tape, [None, None, Some(z)], &[]);
    let zero = b.ins().iconst(ptr, 0);
    b.ins().jump(y_head, &[BlockArg::Value(zero)]);

    b.switch_to_block(y_head);
    let j = b.block_params(y_head)[0];
    let more = b.ins().icmp(IntCC::UnsignedLessThan, j, ny);
    b.ins().brif(more, y_body, &[], z_next, &[]);

    b.switch_to_block(y_body);
    let y = load_splat(b, ys, j);
    let known = emitter(b, t, time).tape_hoisted(tape, [None, Some(y), Some(z)], &known_z);
    let kz = b.ins().imul(k, stride_z);
    let jy = b.ins().imul(j, stride_y);
    let row = b.ins().iadd(kz, jy);
    let row = b.ins().ishl_imm_s(row, 2);
    let row_out = b.ins().iadd(out, row);
    build_row(b, tape, t, time, [xs, row_out, nx], &known, y_next);

    b.switch_to_block(y_next);
    let j1 = b.ins().iadd_imm_s(j, 1);
    b.ins().jump(y_head, &[BlockArg::Value(j1)]);

    b.switch_to_block(z_next);
    let k1 = b.ins().iadd_imm_s(k, 1);
    b.ins().jump(z_head, &[BlockArg::Value(k1)]);

    b.switch_to_block(exit);
    b.ins().return_(&[]);
}

/// The loops over one row of a box, `out[i] = f(xs[i], ..)` for `i < n` (`[xs, out, n]`),
/// with the slots `known` computed; jumps to `done` after. [`BOX_UNROLL`] vectors per
/// iteration, then one vector at a time, then the last one to three points in one vector
/// whose lanes past the row repeat its last point (so nothing past the row is read, and
/// what those lanes store is the last point's value again).
fn build_row(
    b: &mut FunctionBuilder,
    tape: &Tape,
    t: &Target,
    time: Option<Value>,
    [xs, out, n]: [Value; 3],
    known: &[Option<Value>],
    done: cranelift_codegen::ir::Block,
) {
    let ptr = t.ptr();
    let unroll = if t.unroll > 1 { BOX_UNROLL } else { 1 };
    let step = 4 * unroll as i64;
    let main_head = b.create_block();
    let main_body = b.create_block();
    let tail_head = b.create_block();
    let tail_body = b.create_block();
    let last_head = b.create_block();
    let last_body = b.create_block();
    b.append_block_param(main_head, ptr);
    b.append_block_param(tail_head, ptr);
    b.append_block_param(last_head, ptr);
    let zero = b.ins().iconst(ptr, 0);
    b.ins().jump(main_head, &[BlockArg::Value(zero)]);
    let known = [known.to_vec()];

    // `groups` vectors of points from i on. y and z are in `known` whenever the tape reads
    // them, so the inputs' other entries are never used.
    let vectors = |b: &mut FunctionBuilder, i: Value, groups: usize| {
        let off = b.ins().ishl_imm_s(i, 2);
        let (src, dst) = (b.ins().iadd(xs, off), b.ins().iadd(out, off));
        let inputs: Vec<[Value; 3]> = (0..groups)
            .map(|u| [b.ins().load(F32X4, mem(), src, 16 * u as i32); 3])
            .collect();
        let vals = emitter(b, t, time).tape_interleaved_with(tape, &inputs, &known);
        for (u, v) in vals.into_iter().enumerate() {
            b.ins().store(mem(), v, dst, 16 * u as i32);
        }
    };

    b.switch_to_block(main_head);
    let i = b.block_params(main_head)[0];
    let end = b.ins().iadd_imm_s(i, step);
    let fits = b.ins().icmp(IntCC::UnsignedLessThanOrEqual, end, n);
    b.ins()
        .brif(fits, main_body, &[], tail_head, &[BlockArg::Value(i)]);
    b.switch_to_block(main_body);
    vectors(b, i, unroll);
    let next = b.ins().iadd_imm_s(i, step);
    b.ins().jump(main_head, &[BlockArg::Value(next)]);

    b.switch_to_block(tail_head);
    let i = b.block_params(tail_head)[0];
    let end = b.ins().iadd_imm_s(i, 4);
    let fits = b.ins().icmp(IntCC::UnsignedLessThanOrEqual, end, n);
    b.ins()
        .brif(fits, tail_body, &[], last_head, &[BlockArg::Value(i)]);
    b.switch_to_block(tail_body);
    vectors(b, i, 1);
    let next = b.ins().iadd_imm_s(i, 4);
    b.ins().jump(tail_head, &[BlockArg::Value(next)]);

    b.switch_to_block(last_head);
    let i = b.block_params(last_head)[0];
    let more = b.ins().icmp(IntCC::UnsignedLessThan, i, n);
    b.ins().brif(more, last_body, &[], done, &[]);
    b.switch_to_block(last_body);
    let last = b.ins().iadd_imm_s(n, -1);
    let offsets: Vec<Value> = (0..4)
        .map(|l| {
            let at = b.ins().iadd_imm_s(i, l);
            let at = b.ins().umin(at, last);
            b.ins().ishl_imm_s(at, 2)
        })
        .collect();
    let addr = b.ins().iadd(xs, offsets[0]);
    let first = b.ins().load(F32, mem(), addr, 0);
    let mut x = b.ins().scalar_to_vector(F32X4, first);
    for (l, &off) in offsets.iter().enumerate().skip(1) {
        let addr = b.ins().iadd(xs, off);
        let s = b.ins().load(F32, mem(), addr, 0);
        x = b.ins().insertlane(x, s, l as u8);
    }
    let v = emitter(b, t, time).tape_interleaved_with(tape, &[[x; 3]], &known)[0];
    for (l, &off) in offsets.iter().enumerate().rev() {
        let addr = b.ins().iadd(out, off);
        let s = b.ins().extractlane(v, l as u8);
        b.ins().store(mem(), s, addr, 0);
    }
    b.ins().jump(done, &[]);
}

fn emitter<'a, 'b>(
    b: &'a mut FunctionBuilder<'b>,
    t: &Target,
    time: Option<Value>,
) -> Emit<'a, 'b> {
    Emit {
        b,
        ty: F32X4,
        fma: t.fma,
        libm: None,
        ptr: t.ptr(),
        time,
    }
}

/// `base[i]` (an `f32`) in every lane of a vector.
fn load_splat(b: &mut FunctionBuilder, base: Value, i: Value) -> Value {
    let off = b.ins().ishl_imm_s(i, 2);
    let addr = b.ins().iadd(base, off);
    let s = b.ins().load(F32, mem(), addr, 0);
    b.ins().splat(F32X4, s)
}

/// Loads `unroll` vectors of four points starting at point `i` (or, for `unroll == 0`, the
/// single point `i` into every lane), evaluates them, stores the results.
fn emit_points(
    e: &mut Emit,
    tape: &Tape,
    kernel: Kernel,
    params: &[Value],
    i: Value,
    unroll: usize,
) {
    let single = unroll == 0;
    let groups = unroll.max(1);
    // Byte offset of point i in an f32 array.
    let off = e.b.ins().ishl_imm_s(i, 2);
    let addr = |e: &mut Emit, base: Value| e.b.ins().iadd(base, off);
    let load = |e: &mut Emit, base: Value, offset: i32| {
        if single {
            let s = e.b.ins().load(F32, mem(), base, offset);
            e.b.ins().splat(F32X4, s)
        } else {
            e.b.ins().load(F32X4, mem(), base, offset)
        }
    };
    let store = |e: &mut Emit, v: Value, base: Value, offset: i32| {
        if single {
            let s = e.b.ins().extractlane(v, 0);
            e.b.ins().store(mem(), s, base, offset);
        } else {
            e.b.ins().store(mem(), v, base, offset);
        }
    };
    match kernel {
        Kernel::BatchSoa | Kernel::GradBatchSoa => {
            let bases = [addr(e, params[0]), addr(e, params[1]), addr(e, params[2])];
            let inputs: Vec<[Value; 3]> = (0..groups)
                .map(|u| bases.map(|p| load(e, p, 16 * u as i32)))
                .collect();
            if kernel == Kernel::BatchSoa {
                let out = addr(e, params[3]);
                let vals = e.tape_interleaved(tape, &inputs);
                for (u, v) in vals.into_iter().enumerate() {
                    store(e, v, out, 16 * u as i32);
                }
            } else {
                let outs = [params[3], params[4], params[5], params[6]].map(|p| addr(e, p));
                let duals = e.tape_dual_interleaved(tape, &inputs);
                for (u, d) in duals.into_iter().enumerate() {
                    let at = 16 * u as i32;
                    store(e, d.v, outs[0], at);
                    for k in 0..3 {
                        let g = e.partial(d.d[k]);
                        store(e, g, outs[k + 1], at);
                    }
                }
            }
        }
        Kernel::BatchInterleaved => {
            // Point i starts at byte 12 i.
            let off3 = e.b.ins().imul_imm_s(off, 3);
            let base = e.b.ins().iadd(params[0], off3);
            let lanes = if single { 1 } else { 4 };
            let inputs: Vec<[Value; 3]> = (0..groups)
                .map(|u| {
                    [0, 1, 2].map(|k| {
                        let at = |lane: i32| 12 * (lanes * u as i32 + lane) + 4 * k;
                        if single {
                            return load(e, base, at(0));
                        }
                        let first = e.b.ins().load(F32, mem(), base, at(0));
                        let mut v = e.b.ins().scalar_to_vector(F32X4, first);
                        for lane in 1..lanes {
                            let s = e.b.ins().load(F32, mem(), base, at(lane));
                            v = e.b.ins().insertlane(v, s, lane as u8);
                        }
                        v
                    })
                })
                .collect();
            let out = e.b.ins().iadd(params[1], off);
            let vals = e.tape_interleaved(tape, &inputs);
            for (u, v) in vals.into_iter().enumerate() {
                store(e, v, out, 16 * u as i32);
            }
        }
        Kernel::Scalar | Kernel::Grad | Kernel::GradF64 | Kernel::Box => {
            unreachable!("not a loop over points")
        }
    }
}

/// Checks that every operand refers to an earlier instruction.
pub(crate) fn validate(tape: &Tape) -> Result<(), (usize, u32)> {
    for (i, op) in tape.ops.iter().enumerate() {
        let (count, operands) = match *op {
            TapeOp::Input(_) | TapeOp::Const(_) => (0, [0; 3]),
            TapeOp::Unary(_, a) => (1, [a, 0, 0]),
            TapeOp::Binary(_, a, b) => (2, [a, b, 0]),
            TapeOp::Select(c, a, b) => (3, [c, a, b]),
        };
        if let Some(&bad) = operands[..count].iter().find(|&&s| s as usize >= i) {
            return Err((i, bad));
        }
    }
    Ok(())
}
