//! The shared look of every figure: embedded font, text sizes and series colours.

use plotters::style::{register_font, FontStyle, RGBColor};
use std::sync::Once;

/// The family plotters asks for by default. DejaVu Sans is registered under this name from bytes
/// compiled into the binary, so text needs no system font and renders identically everywhere.
pub const FONT: &str = "sans-serif";
pub const TITLE_SIZE: u32 = 26;
pub const LABEL_SIZE: u32 = 18;
pub const TICK_SIZE: u32 = 14;

/// Reference signals (dashed) and event markers (dotted vertical lines).
pub const REFERENCE: RGBColor = RGBColor(0, 0, 0);
pub const MARKER: RGBColor = RGBColor(110, 110, 110);

/// Tableau-10: distinct for up to ten series, and readable by most colour-blind viewers.
const SERIES: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Colour of the `index`-th series (cycles after ten).
pub fn series_colour(index: usize) -> RGBColor {
    SERIES[index % SERIES.len()]
}

/// Registers the embedded fonts with plotters (once per process).
pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let regular = register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let bold = register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
        assert!(
            regular.is_ok() && bold.is_ok(),
            "the embedded DejaVu Sans is a valid TrueType font"
        );
    });
}
