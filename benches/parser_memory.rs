//! Memory and time of reading a scenario: no input of n bytes may make the parser or
//! validator take more than O(n log n) time or a few times n memory.
//!
//! Every input shape a hostile or careless file can take to make the TOML parser build the
//! most per byte, each at two sizes (the largest the scan before the parser lets through,
//! and just under the 1 MiB limit), read
//! by `scenario::load_str` as the program does (size check, character and nesting scans,
//! parse, validation, the error report). A counting allocator measures the peak of the
//! bytes allocated during the call beyond the text itself; the table prints it per input
//! byte, with the time per input byte (the fastest of five reads). Run: `cargo bench --bench parser_memory`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// The system allocator, counting the bytes held now and the most held since the last
/// [`Counting::reset_peak`].
struct Counting;

static HELD: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = HELD.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        unsafe { System.dealloc(p, layout) };
        HELD.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    /// A growing vector's reallocation counts its new size only once (the system allocator
    /// moves large blocks by remapping pages, not by holding two copies).
    unsafe fn realloc(&self, p: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, layout, new_size) };
        if !q.is_null() {
            if new_size >= layout.size() {
                let now = HELD.fetch_add(new_size - layout.size(), Ordering::Relaxed) + new_size - layout.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                HELD.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        q
    }
}

impl Counting {
    fn reset_peak() -> usize {
        let now = HELD.load(Ordering::Relaxed);
        PEAK.store(now, Ordering::Relaxed);
        now
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

const LIMIT: usize = 1 << 20;

/// A shape of input: `unit(i)` repeated after `head`, closed by `tail`.
struct Shape {
    name: &'static str,
    head: String,
    unit: fn(usize) -> String,
    tail: String,
}

impl Shape {
    fn text(&self, units: usize) -> String {
        let mut text = self.head.clone();
        for i in 0..units {
            text.push_str(&(self.unit)(i));
        }
        text.push_str(&self.tail);
        text
    }

    /// The most units whose text is under `size` bytes and, if `accepted`, passes the
    /// scan before the parser (binary search: the scan is linear).
    fn largest(&self, size: usize, accepted: bool) -> String {
        let fits = |k: usize| {
            let t = self.text(k);
            t.len() < size && (!accepted || geardyn::scenario::prescan::excess(&t).is_none())
        };
        let (mut lo, mut hi) = (0usize, size);
        while lo + 1 < hi {
            let mid = (lo + hi) / 2;
            if fits(mid) { lo = mid } else { hi = mid }
        }
        self.text(lo)
    }
}

fn shapes() -> Vec<Shape> {
    let reference = include_str!("../scenarios/bucket_wheel_excavator.toml");
    let shape = |name, head: &str, unit, tail: &str| Shape {
        name,
        head: head.to_string(),
        unit,
        tail: tail.to_string(),
    };
    let (before_runup, runup) = reference.split_at(reference.find("[runup]\n").expect("a [runup] section") + 8);
    vec![
        shape("short keys in one table", "", |i| format!("k{i}=1\n"), ""),
        shape("one array of small numbers", "a=[", |_| "1,".into(), "1]\n"),
        shape("empty lines", "", |_| "\n".into(), ""),
        shape("empty tables of an array", "", |_| "[[c]]\n".into(), ""),
        shape("empty inline tables in an array", "a=[", |_| "{},".into(), "{}]\n"),
        shape(
            "arrays nested 16 deep",
            "a=[",
            |_| "[[[[[[[[[[[[[[1]]]]]]]]]]]]]],".into(),
            "1]\n",
        ),
        shape("dotted keys", "", |i| format!("a.b{i}.c=1\n"), ""),
        shape("one long string", "name=\"", |_| "x".into(), "\"\n"),
        // A field that takes an array, so the values are read into the scenario.
        Shape {
            name: "a long speed table in the reference",
            head: format!("{before_runup}speed_table_rpm = ["),
            unit: |i| format!("[{i},1],"),
            tail: format!("[0,1]]\n{runup}"),
        },
        shape(
            "the reference, comments padded",
            reference,
            |_| "# padding comment line\n".into(),
            "",
        ),
    ]
}

fn main() {
    println!(
        "{:<34} {:>10} {:>14} {:>12} {:>12}  outcome",
        "input", "bytes", "peak extra", "bytes/byte", "ns/byte"
    );
    let (mut worst_ratio, mut worst_bytes) = (0.0f64, 0usize);
    for (title, accepted) in [
        ("the largest text the scan lets through", true),
        ("just under 1 MiB", false),
    ] {
        println!("{title}:");
        for shape in shapes() {
            let text = shape.largest(LIMIT, accepted);
            let n = text.len();
            let base = Counting::reset_peak();
            let start = Instant::now();
            let outcome = match geardyn::scenario::load_str(Path::new("hostile.toml"), text) {
                Ok(_) => "accepted".to_string(),
                Err(e) => {
                    let message = e.to_string();
                    let cut: String = message.chars().take(60).collect();
                    format!("refused: {cut}")
                }
            };
            let mut elapsed = start.elapsed();
            let extra = PEAK.load(Ordering::Relaxed).saturating_sub(base);
            // The time: the fastest of five reads (the first pays for cold caches and pages).
            for _ in 0..4 {
                let text = shape.largest(LIMIT, accepted);
                let start = Instant::now();
                let _ = geardyn::scenario::load_str(Path::new("hostile.toml"), text);
                elapsed = elapsed.min(start.elapsed());
            }
            let ratio = extra as f64 / n as f64;
            worst_ratio = worst_ratio.max(ratio);
            worst_bytes = worst_bytes.max(extra);
            println!(
                "  {:<32} {n:>10} {extra:>14} {ratio:>12.1} {:>12.1}  {outcome}",
                shape.name,
                elapsed.as_nanos() as f64 / n as f64
            );
        }
    }
    println!(
        "\nworst peak: {:.1} MB, {worst_ratio:.1} bytes per input byte (texts over 1 MiB are refused unread)",
        worst_bytes as f64 / 1e6
    );
}
