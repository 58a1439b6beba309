//! The embedded DejaVu Sans (`fonts/`, with its licence): plotters sets the SVG text in it
//! through its `ab_glyph` font path (no system fonts, fontconfig or freetype needed), and the
//! PNG backend rasterises it with ab_glyph.

use plotters::style::FontStyle;

/// The family name the figures' text styles use.
pub(super) const FONT: &str = "sans-serif";

/// The embedded font file.
pub(super) static FONT_BYTES: &[u8] = include_bytes!("fonts/DejaVuSans.ttf");

/// Registers the embedded font with plotters (once per process).
pub(super) fn ensure_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_err() {
            panic!("the embedded DejaVu Sans font does not parse");
        }
    });
}
