//! `flockc render FILE -o OUT.png` and `flockc slice FILE --axis z --at 0`

use anyhow::Context as _;
use flock_runtime::nalgebra::Point3;
use flock_runtime::visual::picture::{self as render, Axis, RenderOptions, View};

use super::shape;
use crate::Status;
use crate::output::Output;

/// Arguments of `flockc render`.
#[derive(clap::Args)]
pub struct Args {
    /// The program (a path, `-`, or a library shape name).
    #[arg(value_name = "FILE")]
    file: String,
    /// The PNG to write.
    #[arg(short, long, value_name = "OUT.png", default_value = "shape.png")]
    output: String,
    /// Picture size in pixels.
    #[arg(long, value_name = "WxH", default_value = "800x600")]
    size: String,
    /// The camera: `auto` (the default: face on for a flat shape such as text, else iso),
    /// `orbit`, `front`, `side`, `top` or `iso` (as `flockc fly --camera`).
    #[arg(
        long,
        alias = "view",
        value_name = "auto|orbit|front|side|top|iso",
        default_value = "auto"
    )]
    camera: String,
    /// Draw drones from a points file (`x,y,z` per line) as glowing dots over a night sky.
    #[arg(long, value_name = "POINTS.csv")]
    drones: Option<String>,
    /// Bounds `x0,y0,z0,x1,y1,z1` instead of the computed ones.
    #[arg(long, value_name = "BOX", allow_hyphen_values = true)]
    bounds: Option<String>,
    /// Also print a small ASCII preview to the terminal.
    #[arg(long)]
    ascii: bool,
    /// For a shape that moves (its program reads `t`): the time in seconds since it began.
    #[arg(long = "time", value_name = "T", default_value_t = 0.0, allow_hyphen_values = true, value_parser = super::parse_time_s)]
    time_s: f64,
}

/// Parses `WxH` for `flag`, each side within `min..=max` pixels.
pub fn parse_size(text: &str, flag: &str, min: u32, max: u32) -> anyhow::Result<(u32, u32)> {
    render::parse_size(text, min, max).map_err(|e| anyhow::anyhow!("`{flag}`: {e}"))
}

/// Parses `--camera`: `auto` is `None` (the picture chooses, [`View::auto`]).
pub fn parse_camera(text: &str) -> anyhow::Result<Option<View>> {
    if text.trim().eq_ignore_ascii_case("auto") {
        return Ok(None);
    }
    text.parse::<View>()
        .map(Some)
        .map_err(|e| anyhow::anyhow!("`--camera {text}`: {e}, or auto"))
}

/// Reads a points file: one `x,y,z` per line; blank lines and `#` comments are ignored; a header
/// line that is not numbers is skipped.
pub fn read_points(path: &str) -> anyhow::Result<Vec<Point3<f64>>> {
    let text = crate::input::read_text(std::path::Path::new(path), crate::input::MAX_DATA_BYTES)?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.split('#').next().unwrap_or("").trim();
        if t.is_empty() {
            continue;
        }
        let v: Result<Vec<f64>, _> = t
            .split(',')
            .take(3)
            .map(|s| s.trim().parse::<f64>())
            .collect();
        match v {
            Ok(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => {
                out.push(Point3::new(v[0], v[1], v[2]))
            }
            _ if i == 0 => continue,
            _ => anyhow::bail!("{path}:{}: expected `x,y,z`, found `{t}`", i + 1),
        }
    }
    Ok(out)
}

/// Renders the shape.
pub fn run(args: Args) -> anyhow::Result<Status> {
    let s = match shape::load_at(&args.file, args.bounds.as_deref(), true, args.time_s)? {
        Ok(s) => s,
        Err(status) => return Ok(status),
    };
    let (width, height) = parse_size(&args.size, "--size", 8, 8192)?;
    let view = parse_camera(&args.camera)?.unwrap_or_else(|| View::auto(&s.bounds, View::Iso));
    let drones = args.drones.as_deref().map(read_points).transpose()?;
    let options = RenderOptions {
        width,
        height,
        view,
        drones,
        ..RenderOptions::default()
    };
    let start = std::time::Instant::now();
    let img = render::render(&s.field, s.bounds, &options);
    let ms = start.elapsed().as_secs_f64() * 1e3;
    write_picture(&img, &args.output)?;
    if args.ascii {
        outln!("{}", render::render_ascii(&s.field, s.bounds, 64, 28))?;
    }
    let b = s.bounds;
    eprintln!(
        "wrote {} ({width}x{height}, {ms:.0} ms); bounds {:.2},{:.2},{:.2} to {:.2},{:.2},{:.2} m",
        args.output, b.min[0], b.min[1], b.min[2], b.max[0], b.max[1], b.max[2]
    );
    Ok(Status::Ok)
}

/// Arguments of `flockc slice`.
#[derive(clap::Args)]
pub struct SliceArgs {
    /// The program (a path, `-`, or a library shape name).
    #[arg(value_name = "FILE")]
    file: String,
    /// The axis normal to the cross-section: x, y or z.
    #[arg(long, default_value = "z")]
    axis: String,
    /// Where along the axis, metres (default: the middle of the shape).
    #[arg(long, allow_hyphen_values = true)]
    at: Option<f64>,
    /// Write a PNG instead of printing ASCII.
    #[arg(short, long, value_name = "OUT.png")]
    output: Option<String>,
    /// Bounds `x0,y0,z0,x1,y1,z1` instead of the computed ones.
    #[arg(long, value_name = "BOX", allow_hyphen_values = true)]
    bounds: Option<String>,
}

/// Prints or writes a cross-section.
pub fn run_slice(args: SliceArgs) -> anyhow::Result<Status> {
    let s = match shape::load(&args.file, args.bounds.as_deref(), true)? {
        Ok(s) => s,
        Err(status) => return Ok(status),
    };
    let (axis, index) = match args.axis.to_ascii_lowercase().as_str() {
        "x" => (Axis::X, 0),
        "y" => (Axis::Y, 1),
        "z" => (Axis::Z, 2),
        other => anyhow::bail!("`--axis {other}`: expected x, y or z"),
    };
    let at = args
        .at
        .unwrap_or(0.5 * (s.bounds.min[index] + s.bounds.max[index]));
    let bounds = s.bounds.expanded(0.1);
    match args.output {
        Some(out) => {
            write_picture(
                &render::slice_image(&s.field, bounds, axis, at, 512, 512),
                &out,
            )?;
            eprintln!("wrote {out}");
        }
        None => out!(
            "{}",
            render::slice_ascii(&s.field, bounds, axis, at, 72, 36)
        )?,
    }
    Ok(Status::Ok)
}

/// Writes a picture to `path` as a PNG, through [`Output`].
pub(super) fn write_picture(img: &render::RgbImage, path: &str) -> anyhow::Result<()> {
    let mut out = Output::create(path)?;
    render::write_png(img, &mut out).with_context(|| format!("writing {path}"))?;
    out.commit()?;
    Ok(())
}
