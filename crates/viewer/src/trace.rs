//! Where a frame's time goes, behind the `GTUBES_VIEW_TRACE` environment variable: every
//! frame carries the instants of its stages (submitted by the UI, taken by the render thread,
//! rendered, packed, arrived on the UI thread, presented), and with the variable set the viewer
//! prints on exit, on stderr, the median of each stage over the full-resolution frames, how long
//! the render pool waited between two of them, and the CPU seconds of each thread
//! (`/proc/self/task`, Linux only) over the same span. Without the variable nothing is kept.

use std::collections::BTreeMap;
use std::time::Instant;

/// The environment variable that turns the breakdown on.
pub const ENV: &str = "GTUBES_VIEW_TRACE";

/// Whether the breakdown was asked for.
pub fn enabled() -> bool {
    std::env::var_os(ENV).is_some_and(|v| !v.is_empty() && v != "0")
}

/// The render thread's instants of one frame.
#[derive(Clone, Copy, Debug)]
pub struct RenderTiming {
    /// When the UI sent the request.
    pub submitted: Instant,
    /// When the render thread took it from the channel.
    pub taken: Instant,
    /// When the render returned.
    pub rendered: Instant,
    /// When the image for the window was packed and the frame was about to be sent.
    pub packed: Instant,
}

/// One frame as the UI saw it.
#[derive(Clone, Copy, Debug)]
struct Record {
    render: RenderTiming,
    /// The frame's event reached the UI thread.
    arrived: Instant,
    /// The next request was sent (after this frame arrived).
    next_submitted: Option<Instant>,
    /// Blit and present of this frame on the UI thread, seconds.
    present: Option<f64>,
    full: bool,
}

/// The records of a session and the thread CPU times at the first full-resolution frame.
#[derive(Default)]
pub struct Trace {
    records: Vec<Record>,
    cpu_at_first_full: Option<(Instant, BTreeMap<String, f64>)>,
}

impl Trace {
    /// A frame arrived on the UI thread.
    pub fn arrived(&mut self, render: RenderTiming, factor: u32, now: Instant) {
        if factor == 1 && self.cpu_at_first_full.is_none() {
            self.cpu_at_first_full = Some((now, thread_cpu()));
        }
        self.records.push(Record {
            render,
            arrived: now,
            next_submitted: None,
            present: None,
            full: factor == 1,
        });
    }

    /// A request was sent: the first one after the last arrived frame is its `next_submitted`.
    pub fn submitted(&mut self, now: Instant) {
        if let Some(r) = self.records.last_mut() {
            r.next_submitted.get_or_insert(now);
        }
    }

    /// The last arrived frame was blitted and presented in `seconds`.
    pub fn presented(&mut self, seconds: f64) {
        if let Some(r) = self.records.last_mut() {
            r.present.get_or_insert(seconds);
        }
    }

    /// The breakdown (one line per stage), or `None` before two full-resolution frames.
    pub fn report(&self) -> Option<String> {
        let full: Vec<&Record> = self.records.iter().filter(|r| r.full).collect();
        if full.len() < 2 {
            return None;
        }
        let ms = |a: Instant, b: Instant| b.saturating_duration_since(a).as_secs_f64() * 1e3;
        let med = |mut v: Vec<f64>| -> f64 {
            v.sort_by(f64::total_cmp);
            if v.is_empty() {
                f64::NAN
            } else {
                v[v.len() / 2]
            }
        };
        let stage =
            |f: &dyn Fn(&Record) -> Option<f64>| med(full.iter().filter_map(|r| f(r)).collect());
        let render = stage(&|r| Some(ms(r.render.taken, r.render.rendered)));
        let pack = stage(&|r| Some(ms(r.render.rendered, r.render.packed)));
        let handoff = stage(&|r| Some(ms(r.render.packed, r.arrived)));
        let to_submit = stage(&|r| r.next_submitted.map(|s| ms(r.arrived, s)));
        let queue = stage(&|r| Some(ms(r.render.submitted, r.render.taken)));
        let present = stage(&|r| r.present.map(|s| s * 1e3));
        // The pool's wait: from the end of one full frame's render to the start of the next
        // render (whatever its resolution), over consecutive records.
        let mut idle = Vec::new();
        let mut period = Vec::new();
        for w in self.records.windows(2) {
            if w[0].full && w[1].full {
                idle.push(ms(w[0].render.rendered, w[1].render.taken));
                period.push(ms(w[0].arrived, w[1].arrived));
            }
        }
        let (first, last) = (full[0].arrived, full[full.len() - 1].arrived);
        let span = ms(first, last) / 1e3;
        let mut out = format!(
            "{ENV}: {} full-resolution frames over {span:.2} s ({:.1} fps), medians in ms:\n\
             \x20 render (render thread, the pool)   {render:7.2}\n\
             \x20 accumulate + pack (render thread)  {pack:7.2}\n\
             \x20 event to the UI thread             {handoff:7.2}\n\
             \x20 UI: arrival to next request        {to_submit:7.2}\n\
             \x20 request to the render thread       {queue:7.2}\n\
             \x20 UI: blit + present                 {present:7.2}\n\
             \x20 pool idle between renders          {:7.2}\n\
             \x20 frame period (arrival to arrival)  {:7.2}\n",
            full.len(),
            (full.len() - 1) as f64 / span.max(1e-9),
            med(idle),
            med(period),
        );
        if let Some((_, before)) = &self.cpu_at_first_full {
            let after = thread_cpu();
            let mut total = 0.0;
            out.push_str("  CPU seconds per thread over the full-resolution frames:\n");
            for (name, t) in &after {
                let d = t - before.get(name).copied().unwrap_or(0.0);
                total += d;
                if d > 0.0 {
                    out.push_str(&format!(
                        "    {name:<24} {d:6.2} ({:4.0}% of the span)\n",
                        100.0 * d / span.max(1e-9)
                    ));
                }
            }
            out.push_str(&format!(
                "    {:<24} {total:6.2} ({:.2} cores)\n",
                "all",
                total / span.max(1e-9)
            ));
        }
        Some(out)
    }
}

/// CPU seconds (user + system) of each thread of this process by name (threads of the same
/// name summed); empty where `/proc` is not there.
fn thread_cpu() -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else {
        return out;
    };
    // Clock ticks per second: 100 on every Linux this runs on (USER_HZ).
    const HZ: f64 = 100.0;
    for e in dir.flatten() {
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        // `pid (comm) state ...`: comm may hold spaces, so split at the last ')'.
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let name = stat[open + 1..close].to_string();
        let fields: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        // After the comm: state is field 3, utime 14 and stime 15 (1-based) of the whole line.
        let (Some(u), Some(s)) = (fields.get(11), fields.get(12)) else {
            continue;
        };
        let t = u.parse::<f64>().unwrap_or(0.0) + s.parse::<f64>().unwrap_or(0.0);
        *out.entry(name).or_insert(0.0) += t / HZ;
    }
    out
}
