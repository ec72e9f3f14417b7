//! The report's figures as PNG as well as SVG (for documents and issue trackers that show no
//! SVG): rendered by resvg from the very SVG text, with the machine's fonts.

use resvg::{tiny_skia, usvg};
use std::path::Path;

/// Renders SVG text to PNG files; loads the system fonts once.
pub struct Rasterizer {
    options: usvg::Options<'static>,
    /// Pixels per SVG unit (2: sharp on high-density screens).
    scale: f32,
}

impl Rasterizer {
    pub fn new(scale: f32) -> Self {
        let mut options = usvg::Options::default();
        let db = options.fontdb_mut();
        db.load_system_fonts();
        // The figures ask for "sans-serif"; fontdb maps it to Arial unless told otherwise, which
        // few Linux machines have: take a sans face the machine has.
        let families: Vec<String> = db
            .faces()
            .flat_map(|f| f.families.iter().map(|(n, _)| n.clone()))
            .collect();
        let pick = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "FreeSans", "Arial"]
            .iter()
            .find(|want| families.iter().any(|f| f == *want))
            .map(|s| s.to_string())
            .or_else(|| families.first().cloned());
        if let Some(f) = pick {
            db.set_sans_serif_family(f.clone());
            options.font_family = f;
        }
        Self { options, scale }
    }

    /// The PNG bytes of `svg`.
    pub fn png(&self, svg: &str) -> Result<Vec<u8>, String> {
        let tree = usvg::Tree::from_str(svg, &self.options).map_err(|e| format!("SVG: {e}"))?;
        let size = tree.size();
        let (w, h) = (
            (size.width() * self.scale).ceil() as u32,
            (size.height() * self.scale).ceil() as u32,
        );
        let mut pixmap = tiny_skia::Pixmap::new(w, h).ok_or_else(|| format!("cannot make a {w} x {h} image"))?;
        resvg::render(
            &tree,
            tiny_skia::Transform::from_scale(self.scale, self.scale),
            &mut pixmap.as_mut(),
        );
        pixmap.encode_png().map_err(|e| format!("PNG: {e}"))
    }

    pub fn write(&self, svg: &str, path: &Path) -> Result<(), String> {
        let bytes = self.png(svg)?;
        std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_figure_renders_to_a_png_of_its_size_times_the_scale_with_ink_where_it_draws() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" width="40" height="20"><rect width="100%" height="100%" fill="white"/><rect x="0" y="0" width="20" height="20" fill="#ff0000"/></svg>"##;
        let png = Rasterizer::new(2.0).png(svg).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let img = tiny_skia::Pixmap::decode_png(&png).unwrap();
        assert_eq!((img.width(), img.height()), (80, 40));
        let px = |x: u32, y: u32| img.pixel(x, y).unwrap();
        assert_eq!((px(10, 10).red(), px(10, 10).green()), (255, 0), "red half");
        assert_eq!((px(70, 10).red(), px(70, 10).green()), (255, 255), "white half");
    }
}
