//! Rendering into an RGB buffer and PNG encoding.

use crate::error::PlotError;
use crate::text::Raster;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Renders with `draw` into a white `w` x `h` RGB8 buffer.
pub(crate) fn render_rgb<F>(w: u32, h: u32, draw: F) -> Result<Vec<u8>, PlotError>
where
    F: FnOnce(&DrawingArea<Raster<'_>, Shift>) -> Result<(), PlotError>,
{
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = Raster::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present().map_err(|e| PlotError::Draw(e.to_string()))?;
    }
    Ok(buf)
}

/// Encodes an RGB8 buffer as PNG.
pub(crate) fn encode_png(w: u32, h: u32, rgb: &[u8]) -> Result<Vec<u8>, PlotError> {
    let mut out = Vec::with_capacity(rgb.len() / 8);
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        let mut wr = enc
            .write_header()
            .map_err(|e| PlotError::Encode(format!("PNG header: {e}")))?;
        wr.write_image_data(rgb)
            .map_err(|e| PlotError::Encode(format!("PNG data: {e}")))?;
        wr.finish()
            .map_err(|e| PlotError::Encode(format!("PNG end: {e}")))?;
    }
    Ok(out)
}
