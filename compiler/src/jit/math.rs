//! Inline `f32` approximations of the transcendental functions.
//!
//! Each function is branch-free straight-line code built from Cranelift instructions that exist
//! on `f32` and on `f32x4` (arithmetic, comparisons, bit selects, integer bit tricks), so the
//! batch kernels never leave the vector unit for a per-lane libcall. The polynomials are the
//! classic Cephes single-precision minimax fits (Moshier), with range reduction rewritten
//! without branches. The `f64` kernel does not use them: it calls `libm`, like the interpreter.
//!
//! The error bounds below are the maxima measured by `tests/jit_conformance.rs`
//! (`transcendental_error_bounds`) against `libm` in `f64`, over the stated ranges; "ulp" is the
//! unit in the last place of the `f32` result. Accuracy degrades outside the ranges but the
//! special values (infinities, NaN, signed zeros, domain errors) follow `libm`.

use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{InstBuilder, Value};

use super::lower::{Emit, Mask};

const FRAC_PI_2: f64 = std::f64::consts::FRAC_PI_2;
const PI: f64 = std::f64::consts::PI;

impl Emit<'_, '_> {
    /// Reduces `x` to `r` in `[-pi/4, pi/4]` and its quadrant `q` (an integer), with
    /// `x = r + q pi/2`. Cody-Waite with a three-part pi/2, exact for `|q| < 2^15`.
    fn reduce_half_pi(&mut self, x: Value) -> (Value, Value) {
        let k = self.c(std::f64::consts::FRAC_2_PI);
        let j = self.mul(x, k);
        let j = self.b.ins().nearest(j);
        let mut r = x;
        for part in [
            -1.5703125,
            -4.837512969970703125e-4,
            -7.54978995489188216e-8,
        ] {
            let p = self.c(part);
            r = self.mul_add(j, p, r);
        }
        let ity = self.int_ty();
        let q = self.b.ins().fcvt_to_sint_sat(ity, j);
        (r, q)
    }

    /// sin and cos of `r` in `[-pi/4, pi/4]`.
    fn sin_cos_core(&mut self, r: Value) -> (Value, Value) {
        let z = self.mul(r, r);
        let sp = self.poly(z, &[-1.9515295891e-4, 8.3321608736e-3, -1.6666654611e-1]);
        let rz = self.mul(r, z);
        let s = self.mul_add(rz, sp, r);
        let cp = self.poly(
            z,
            &[
                2.443315711809948e-5,
                -1.388731625493765e-3,
                4.166664568298827e-2,
            ],
        );
        let zz = self.mul(z, z);
        let half = self.c(-0.5);
        let one = self.c(1.0);
        let c0 = self.mul_add(z, half, one);
        let c = self.mul_add(zz, cp, c0);
        (s, c)
    }

    /// `(sin x, cos x)` sharing one range reduction.
    ///
    /// Error for `|x| <= 1000`: at most 3 ulp or `1e-7` absolute (near the zeros); measured
    /// 2.45 ulp (sin) and 1.48 ulp (cos), absolute `9e-8`. Infinite or NaN `x` gives NaN.
    pub fn sin_cos(&mut self, x: Value) -> (Value, Value) {
        let (r, q) = self.reduce_half_pi(x);
        let (s, c) = self.sin_cos_core(r);
        let zero = self.ic(0);
        let one = self.ic(1);
        let two = self.ic(2);
        // sin x: quadrant 0: s, 1: c, 2: -s, 3: -c; cos x is sin of quadrant q + 1.
        let odd_bit = self.b.ins().band(q, one);
        let odd = self.icmp(IntCC::NotEqual, odd_bit, zero);
        let sin_mag = self.sel(odd, c, s);
        let cos_mag = self.sel(odd, s, c);
        let sin_sign = self.b.ins().band(q, two);
        let sin_sign = self.b.ins().ishl_imm_u(sin_sign, 30);
        let q1 = self.b.ins().iadd(q, one);
        let cos_sign = self.b.ins().band(q1, two);
        let cos_sign = self.b.ins().ishl_imm_u(cos_sign, 30);
        let sin = self.xor_sign(sin_mag, sin_sign);
        let cos = self.xor_sign(cos_mag, cos_sign);
        (sin, cos)
    }

    /// `tan x` as a quotient of the sin and cos polynomials.
    ///
    /// Error on `[-1.5, 1.5]`: at most 4 ulp (measured 3.04). Near the poles the condition
    /// number makes any `f32` evaluation differ from `f64` by far more than that.
    pub fn tan(&mut self, x: Value) -> Value {
        let (r, q) = self.reduce_half_pi(x);
        let (s, c) = self.sin_cos_core(r);
        // q even: s / c; q odd: -c / s
        let zero = self.ic(0);
        let one = self.ic(1);
        let odd_bit = self.b.ins().band(q, one);
        let odd = self.icmp(IntCC::NotEqual, odd_bit, zero);
        let num = self.sel(odd, c, s);
        let den = self.sel(odd, s, c);
        let t = self.div(num, den);
        let sign = self.b.ins().ishl_imm_u(odd_bit, 31);
        self.xor_sign(t, sign)
    }

    /// The atan polynomial, for `|t| <= tan(pi/8)`.
    fn atan_poly(&mut self, t: Value) -> Value {
        let z = self.mul(t, t);
        let p = self.poly(
            z,
            &[
                8.05374449538e-2,
                -1.38776856032e-1,
                1.99777106478e-1,
                -3.33329491539e-1,
            ],
        );
        let tz = self.mul(t, z);
        self.mul_add(tz, p, t)
    }

    /// `atan x`. Error on `[-100, 100]`: at most 3 ulp (measured 1.69); `atan(+-inf) = +-pi/2`.
    pub fn atan(&mut self, x: Value) -> Value {
        let a = self.abs(x);
        let t3p8 = self.c(2.414213562373095);
        let tp8 = self.c(0.4142135623730950);
        let big = self.cmp(FloatCC::GreaterThan, a, t3p8);
        let mid = self.cmp(FloatCC::GreaterThan, a, tp8);
        let one = self.c(1.0);
        let minus_one = self.c(-1.0);
        let zero = self.c(0.0);
        let (p2, p4) = (self.c(FRAC_PI_2), self.c(FRAC_PI_2 / 2.0));
        let y0 = self.sel(mid, p4, zero);
        let y0 = self.sel(big, p2, y0);
        let am1 = self.sub(a, one);
        let ap1 = self.add(a, one);
        let num = self.sel(mid, am1, a);
        let num = self.sel(big, minus_one, num);
        let den = self.sel(mid, ap1, one);
        let den = self.sel(big, a, den);
        let t = self.div(num, den);
        let r = self.atan_poly(t);
        let r = self.add(y0, r);
        let sign = self.sign_bits(x);
        self.xor_sign(r, sign)
    }

    /// `atan2(y, x)`, the angle of the point `(x, y)`, with `libm`'s signed zeros and
    /// infinities. Error on `[-10, 10]^2`: at most 4 ulp (measured 3.10).
    pub fn atan2(&mut self, y: Value, x: Value) -> Value {
        let ax = self.abs(x);
        let ay = self.abs(y);
        let mx = self.max(ax, ay);
        let mn = self.min(ax, ay);
        let t = self.div(mn, mx);
        let zero = self.c(0.0);
        let one = self.c(1.0);
        let inf = self.c(f64::INFINITY);
        let both_zero = self.cmp(FloatCC::Equal, mx, zero);
        let t = self.sel(both_zero, zero, t);
        let both_inf = self.cmp(FloatCC::Equal, mn, inf);
        let t = self.sel(both_inf, one, t);
        // t in [0, 1]: one reduction step around tan(pi/8).
        let tp8 = self.c(0.4142135623730950);
        let mid = self.cmp(FloatCC::GreaterThan, t, tp8);
        let tm1 = self.sub(t, one);
        let tp1 = self.add(t, one);
        let num = self.sel(mid, tm1, t);
        let den = self.sel(mid, tp1, one);
        let u = self.div(num, den);
        let r = self.atan_poly(u);
        let p4 = self.c(FRAC_PI_2 / 2.0);
        let r4 = self.add(p4, r);
        let r = self.sel(mid, r4, r);
        let p2 = self.c(FRAC_PI_2);
        let steep = self.cmp(FloatCC::GreaterThan, ay, ax);
        let r2 = self.sub(p2, r);
        let r = self.sel(steep, r2, r);
        let pi = self.c(PI);
        let xs = self.sign_bits(x);
        let izero = self.ic(0);
        let left = self.icmp(IntCC::NotEqual, xs, izero);
        let rl = self.sub(pi, r);
        let r = self.sel(left, rl, r);
        let ys = self.sign_bits(y);
        self.xor_sign(r, ys)
    }

    /// `(|x| > 0.5, asin s)` shared by asin and acos, where `s` is `|x|` up to 0.5 and
    /// `sqrt((1 - |x|) / 2)` above.
    fn asin_core(&mut self, x: Value) -> (Mask, Value) {
        let a = self.abs(x);
        let half = self.c(0.5);
        let big_m = self.cmp(FloatCC::GreaterThan, a, half);
        let one = self.c(1.0);
        let om = self.sub(one, a);
        let zb = self.mul(om, half);
        let zs = self.mul(a, a);
        let z = self.sel(big_m, zb, zs);
        let sq = self.sqrt(z);
        let s = self.sel(big_m, sq, a);
        let p = self.poly(
            z,
            &[
                4.2163199048e-2,
                2.4181311049e-2,
                4.5470025998e-2,
                7.4953002686e-2,
                1.6666752422e-1,
            ],
        );
        let sz = self.mul(s, z);
        let r = self.mul_add(sz, p, s);
        (big_m, r)
    }

    /// `asin x`. Error on `[-1, 1]`: at most 3 ulp (measured 2.29); NaN outside.
    pub fn asin(&mut self, x: Value) -> Value {
        let (big, r) = self.asin_core(x);
        let p2 = self.c(FRAC_PI_2);
        let r2 = self.add(r, r);
        let rb = self.sub(p2, r2);
        let r = self.sel(big, rb, r);
        let sign = self.sign_bits(x);
        self.xor_sign(r, sign)
    }

    /// `acos x`. Error on `[-1, 1]`: at most 3 ulp (measured 1.22); NaN outside.
    pub fn acos(&mut self, x: Value) -> Value {
        let (big, r) = self.asin_core(x);
        let zero = self.c(0.0);
        let neg = self.cmp(FloatCC::LessThan, x, zero);
        // |x| > 0.5: 2 r, or pi - 2 r for negative x; otherwise pi/2 - asin x.
        let r2 = self.add(r, r);
        let pi = self.c(PI);
        let pr = self.sub(pi, r2);
        let rb = self.sel(neg, pr, r2);
        let sign = self.sign_bits(x);
        let rs = self.xor_sign(r, sign);
        let p2 = self.c(FRAC_PI_2);
        let small = self.sub(p2, rs);
        self.sel(big, rb, small)
    }

    /// `e^x`. Error on `[-87, 88]`: at most 3 ulp (measured 1.24); subnormal results are
    /// rounded twice (absolute error below `2^-149`); infinity above 88.72, 0 below -104.
    pub fn exp(&mut self, x: Value) -> Value {
        let lo = self.c(-104.0);
        let hi = self.c(89.0);
        let xc = self.max(x, lo);
        let xc = self.min(xc, hi);
        let l2e = self.c(std::f64::consts::LOG2_E);
        let k = self.mul(xc, l2e);
        let k = self.b.ins().nearest(k);
        let c1 = self.c(-0.693359375);
        let c2 = self.c(2.12194440e-4);
        let r = self.mul_add(k, c1, xc);
        let r = self.mul_add(k, c2, r);
        let p = self.poly(
            r,
            &[
                1.9875691500e-4,
                1.3981999507e-3,
                8.3334519073e-3,
                4.1665795894e-2,
                1.6666665459e-1,
                5.0000001201e-1,
            ],
        );
        let rr = self.mul(r, r);
        let one = self.c(1.0);
        let r1 = self.add(r, one);
        let y = self.mul_add(p, rr, r1);
        // 2^k as two factors 2^(k/2) so that k in [-150, 128] never leaves the normal range.
        let ity = self.int_ty();
        let ki = self.b.ins().fcvt_to_sint_sat(ity, k);
        let k1 = self.b.ins().sshr_imm_u(ki, 1);
        let k2 = self.b.ins().isub(ki, k1);
        let bias = self.ic(127);
        let s = [k1, k2].map(|k| {
            let e = self.b.ins().iadd(k, bias);
            let e = self.b.ins().ishl_imm_u(e, 23);
            self.float_of_bits(e)
        });
        let y = self.mul(y, s[0]);
        self.mul(y, s[1])
    }

    /// `ln x`. Error on `[1e-30, 1000]`: at most 3 ulp or `1e-7` absolute near `x = 1`
    /// (measured 0.75 ulp); subnormal `x` is handled; `ln 0 = -inf`, NaN below 0.
    pub fn ln(&mut self, x: Value) -> Value {
        let min_normal = self.c(f64::from(f32::MIN_POSITIVE));
        let small = self.cmp(FloatCC::LessThan, x, min_normal);
        let scale = self.c(8388608.0); // 2^23
        let xs = self.mul(x, scale);
        let xs = self.sel(small, xs, x);
        let bits = self.bits_of(xs);
        let e = self.b.ins().ushr_imm_u(bits, 23);
        let bias = self.ic(127);
        let e = self.b.ins().isub(e, bias);
        let mant_mask = self.ic(0x007f_ffff);
        let one_bits = self.ic(0x3f80_0000);
        let m = self.b.ins().band(bits, mant_mask);
        let m = self.b.ins().bor(m, one_bits);
        let m = self.float_of_bits(m); // [1, 2)
        let sqrt2 = self.c(std::f64::consts::SQRT_2);
        let big = self.cmp(FloatCC::GreaterThan, m, sqrt2);
        let half = self.c(0.5);
        let mh = self.mul(m, half);
        let m = self.sel(big, mh, m);
        let ef = self.b.ins().fcvt_from_sint(self.ty, e);
        let bump = self.mask_to_float(big);
        let ef = self.add(ef, bump);
        let k23 = self.c(23.0);
        let zero = self.c(0.0);
        let adj = self.sel(small, k23, zero);
        let ef = self.sub(ef, adj);
        let one = self.c(1.0);
        let f = self.sub(m, one);
        let z = self.mul(f, f);
        let p = self.poly(
            f,
            &[
                7.0376836292e-2,
                -1.1514610310e-1,
                1.1676998740e-1,
                -1.2420140846e-1,
                1.4249322787e-1,
                -1.6668057665e-1,
                2.0000714765e-1,
                -2.4999993993e-1,
                3.3333331174e-1,
            ],
        );
        let fz = self.mul(f, z);
        let y = self.mul(p, fz);
        let c2 = self.c(-2.12194440e-4);
        let y = self.mul_add(ef, c2, y);
        let mhalf = self.c(-0.5);
        let y = self.mul_add(z, mhalf, y);
        let r = self.add(f, y);
        let c1 = self.c(0.693359375);
        let r = self.mul_add(ef, c1, r);
        // Special values: ln inf = inf, ln 0 = -inf, ln of a negative or NaN is NaN.
        let inf = self.c(f64::INFINITY);
        let is_inf = self.cmp(FloatCC::Equal, x, inf);
        let r = self.sel(is_inf, inf, r);
        let ninf = self.c(f64::NEG_INFINITY);
        let is_zero = self.cmp(FloatCC::Equal, x, zero);
        let r = self.sel(is_zero, ninf, r);
        let nan = self.c(f64::NAN);
        let bad = self.cmp(FloatCC::UnorderedOrLessThan, x, zero);
        self.sel(bad, nan, r)
    }

    /// `(a^b, ln |a|)`, as `exp(b ln |a|)` with `libm`'s rules for negative bases (integer
    /// exponents only), zeros, ones and infinities. Error: at most `2 + 2 |b ln a|` ulp
    /// (checked on `a` in `[0.01, 10]`, `b` in `[-4, 4]`): the absolute error of `ln a`, scaled
    /// by `b`, becomes relative error of the result, so large results lose accuracy.
    pub fn pow(&mut self, a: Value, b: Value) -> (Value, Value) {
        let aa = self.abs(a);
        let l = self.ln(aa);
        let t = self.mul(b, l);
        let v = self.exp(t);
        let fb = self.floor(b);
        let is_int = self.cmp(FloatCC::Equal, fb, b);
        let half = self.c(0.5);
        let h = self.mul(b, half);
        let fh = self.floor(h);
        let half_frac = self.cmp(FloatCC::NotEqual, fh, h);
        let odd = self.and_m(is_int, half_frac);
        let sa = self.sign_bits(a);
        let izero = self.ic(0);
        let neg = self.icmp(IntCC::NotEqual, sa, izero);
        let flip = self.and_m(neg, odd);
        let nv = self.neg(v);
        let v = self.sel(flip, nv, v);
        let zero = self.c(0.0);
        let ninf = self.c(f64::NEG_INFINITY);
        let below = self.cmp(FloatCC::LessThan, a, zero);
        let finite = self.cmp(FloatCC::GreaterThan, a, ninf);
        let neg_finite = self.and_m(below, finite);
        let frac = self.not_m(is_int);
        let domain = self.and_m(neg_finite, frac);
        let nan = self.c(f64::NAN);
        let v = self.sel(domain, nan, v);
        let one = self.c(1.0);
        let inf = self.c(f64::INFINITY);
        let b0 = self.cmp(FloatCC::Equal, b, zero);
        let a1 = self.cmp(FloatCC::Equal, a, one);
        let aa1 = self.cmp(FloatCC::Equal, aa, one);
        let ab = self.abs(b);
        let binf = self.cmp(FloatCC::Equal, ab, inf);
        let m1inf = self.and_m(aa1, binf);
        let ones = self.or_m(b0, a1);
        let ones = self.or_m(ones, m1inf);
        let v = self.sel(ones, one, v);
        (v, l)
    }
}
