//! JPEG decoding as Mitsuba 3 decodes it, byte for byte.
//!
//! Mitsuba 3 reads JPEG files with libjpeg-turbo (its `ext/` copy), through the library's
//! scanline interface with every decompression setting at its default: the accurate integer
//! IDCT (`JDCT_ISLOW`), fancy (triangle-filter) chroma upsampling, no block smoothing, and the
//! default output colour space: grey for a one-component file, RGB for YCbCr and RGB files
//! (the Adobe marker's transform flag honoured). A CMYK or YCCK file (four output components)
//! is refused there ("Unsupported number of components"), EXIF orientation is ignored, and a
//! file of 12-bit samples is refused by the library itself. Every step of that decoder is
//! integer arithmetic, and libjpeg-turbo's SIMD kernels for those settings are bit-exact with
//! its C code, so the bytes do not depend on the CPU.
//!
//! refray decodes with the same code: libjpeg-turbo's decoder as carried by mozjpeg
//! (`mozjpeg-sys`, compiled from source by the C compiler, without its SIMD assembly, so only
//! a C compiler is needed and the output is the portable C code's on every CPU), with the same
//! defaults. Pure-Rust decoders were measured against Mitsuba and differ by up to 4 levels in a
//! few percent of bytes (other IDCT roundings and chroma upsampling); this one matches on every
//! kind tested (baseline, progressive, arithmetic-coded, restart intervals, 4:4:4, 4:2:2,
//! 4:2:0, 4:4:0, 4:1:1, greyscale, RGB without colour transform, odd sizes;
//! `tests/jpeg.rs` checks files of each kind against Mitsuba's own bytes).
//!
//! Where refray is stricter: a warning from the library (corrupt or truncated data, which
//! libjpeg decodes anyway, padding the image) is an error here, naming what the library found,
//! since a silently padded texture is a wrong image.
//!
//! libjpeg reports errors through a callback that must not return; here it unwinds (without
//! the panic hook: no panic message) to [`run`], which turns it into an error and frees the
//! decoder. The C code is built with unwind tables (`mozjpeg-sys`'s `unwinding` feature).
#![allow(unsafe_code)]

use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};

use mozjpeg_sys::{
    J_COLOR_SPACE, J_DCT_METHOD, JPEG_LIB_VERSION, jpeg_common_struct, jpeg_decompress_struct,
    jpeg_error_mgr,
};

/// What a JPEG file's header says, read before anything is decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    pub width: u32,
    pub height: u32,
    /// Channels of the decoded image: 1 (grey) or 3 (RGB).
    pub channels: u32,
}

/// A decoded JPEG: `width × height` texels of `channels` bytes, row-major from the top row.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Decoded {
    pub width: u32,
    pub height: u32,
    pub channels: u32,
    pub data: Vec<u8>,
}

/// Whether JPEG files are decoded as a draft (libjpeg's fast integer IDCT, chroma upsampled
/// by replication): never, but in a build with the `mutations` feature the validation suite's
/// `jpeg_draft_decode` error turns it on for one process (textures are decoded as the scene
/// loads, before any render setting is applied).
#[cfg(feature = "mutations")]
pub static DRAFT_DECODE_MUTATION: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

/// Mitsuba's settings: the library's defaults, stated (the accurate integer IDCT, fancy
/// upsampling), or the draft of the `jpeg_draft_decode` error.
fn set_decoding(cinfo: &mut jpeg_decompress_struct) {
    cinfo.dct_method = J_DCT_METHOD::JDCT_ISLOW;
    cinfo.do_fancy_upsampling = 1;
    #[cfg(feature = "mutations")]
    if DRAFT_DECODE_MUTATION.load(std::sync::atomic::Ordering::Relaxed) {
        cinfo.dct_method = J_DCT_METHOD::JDCT_IFAST;
        cinfo.do_fancy_upsampling = 0;
    }
}

/// The header of the JPEG file held in `bytes`: its size and channels, or why refray does not
/// read it (not a JPEG, corrupt, 12-bit samples, CMYK or YCCK, lossless or another process
/// libjpeg does not decode).
///
/// # Errors
/// The reason, in words (without the file's name).
pub fn header(bytes: &[u8]) -> Result<Header, String> {
    run(bytes, header_of)
}

/// Decodes the JPEG file held in `bytes` as Mitsuba does ([module docs](self)), refusing
/// before anything is allocated a file whose header claims more than `max_texels` texels.
///
/// # Errors
/// As [`header`], a size past `max_texels`, and any error or warning the decoder reports on
/// the data.
pub fn decode(bytes: &[u8], max_texels: u64) -> Result<Decoded, String> {
    run(bytes, |cinfo| {
        let h = header_of(cinfo)?;
        let texels = u64::from(h.width) * u64::from(h.height);
        if texels > max_texels {
            return Err(format!(
                "the header claims {}×{} texels, more than the {max_texels} allowed",
                h.width, h.height
            ));
        }
        set_decoding(cinfo);
        // SAFETY: `cinfo` holds a header read from the source `run` set up.
        unsafe { mozjpeg_sys::jpeg_start_decompress(cinfo) };
        let (w, ht, c) = (
            cinfo.output_width,
            cinfo.output_height,
            cinfo.output_components,
        );
        if (w, ht, c) != (h.width, h.height, h.channels as i32) {
            return Err(format!(
                "the decoder gives {w}×{ht} texels of {c} components, not the header's {}×{} \
                 of {}",
                h.width, h.height, h.channels
            ));
        }
        let row = w as usize * h.channels as usize;
        let mut data = vec![0u8; row * ht as usize];
        for line in data.chunks_exact_mut(row) {
            let mut ptr = line.as_mut_ptr();
            // SAFETY: `ptr` is one row of `row` bytes, the width the decoder writes.
            let n = unsafe { mozjpeg_sys::jpeg_read_scanlines(cinfo, &mut ptr, 1) };
            if n != 1 {
                return Err("the decoder stopped before the last row".to_owned());
            }
        }
        // SAFETY: every scanline was read.
        unsafe { mozjpeg_sys::jpeg_finish_decompress(cinfo) };
        Ok(Decoded {
            width: w,
            height: ht,
            channels: h.channels,
            data,
        })
    })
}

/// Reads the header into `cinfo` and refuses what Mitsuba does not read.
fn header_of(cinfo: &mut jpeg_decompress_struct) -> Result<Header, String> {
    // SAFETY: `cinfo` was created with a memory source by `run`.
    unsafe { mozjpeg_sys::jpeg_read_header(cinfo, 1) };
    let channels = match cinfo.out_color_space {
        J_COLOR_SPACE::JCS_GRAYSCALE => 1,
        J_COLOR_SPACE::JCS_RGB => 3,
        J_COLOR_SPACE::JCS_CMYK | J_COLOR_SPACE::JCS_YCCK => {
            return Err(format!(
                "a {} JPEG ({} components); refray reads greyscale and colour (YCbCr or RGB) \
                 JPEG files, as Mitsuba does",
                if cinfo.jpeg_color_space == J_COLOR_SPACE::JCS_YCCK {
                    "YCCK (CMYK)"
                } else {
                    "CMYK"
                },
                cinfo.num_components
            ));
        }
        other => {
            return Err(format!(
                "a JPEG of {} components in an unknown colour space ({other:?}); refray reads \
                 greyscale and colour (YCbCr or RGB) JPEG files",
                cinfo.num_components
            ));
        }
    };
    Ok(Header {
        width: cinfo.image_width,
        height: cinfo.image_height,
        channels,
    })
}

/// The payload an error unwinds with from the library to [`run`].
struct LibraryError(String);

/// The library's message for its last error or warning.
fn message(common: &mut jpeg_common_struct) -> String {
    /// `format_message` as the C library declares it: it writes into its buffer, which the
    /// binding's `&[u8; 80]` would tell the compiler it does not.
    type FormatMessage = unsafe extern "C-unwind" fn(*mut jpeg_common_struct, *mut u8);
    let mut buffer = [0u8; 80];
    // SAFETY: `err` is the error manager `run` installed; its `format_message` is the
    // library's own, called with the C signature (pointer arguments, the same ABI), and it
    // writes a NUL-terminated message of at most 80 bytes (JMSG_LENGTH_MAX) into `buffer`.
    unsafe {
        if let Some(format) = (*common.err).format_message {
            let format: FormatMessage = std::mem::transmute(format);
            format(common, buffer.as_mut_ptr());
        }
    }
    let end = buffer.iter().position(|&b| b == 0).unwrap_or(buffer.len());
    String::from_utf8_lossy(&buffer[..end]).into_owned()
}

/// The library's fatal-error callback: unwinds to [`run`] with the message.
unsafe extern "C-unwind" fn error_exit(common: &mut jpeg_common_struct) {
    let text = message(common);
    resume_unwind(Box::new(LibraryError(text)));
}

/// The library's message callback: trace messages (level ≥ 0) are dropped, a warning
/// (level −1: corrupt data the library would decode anyway) is an error.
unsafe extern "C-unwind" fn emit_message(common: &mut jpeg_common_struct, level: i32) {
    if level < 0 {
        let text = message(common);
        resume_unwind(Box::new(LibraryError(format!(
            "{text} (the data is corrupt or truncated)"
        ))));
    }
}

/// Runs `body` on a decompressor reading `bytes`, the library's errors caught, the
/// decompressor destroyed whatever happens.
fn run<T>(
    bytes: &[u8],
    body: impl FnOnce(&mut jpeg_decompress_struct) -> Result<T, String>,
) -> Result<T, String> {
    // The library takes the source length as an unsigned long.
    let len = std::ffi::c_ulong::try_from(bytes.len())
        .map_err(|_| "the file is too large for the JPEG decoder".to_owned())?;
    // SAFETY: both structs are plain C data, valid when zeroed; `jpeg_std_error` fills the
    // error manager and `jpeg_CreateDecompress` the decompressor (with this library's version
    // and struct size), before either is used. The error manager and `bytes` outlive the
    // decompressor, which is destroyed below on every path; an error unwinds out of the
    // library (built with unwind tables) into `catch_unwind`, never past it.
    unsafe {
        let mut err: jpeg_error_mgr = std::mem::zeroed();
        let mut cinfo: jpeg_decompress_struct = std::mem::zeroed();
        let handlers = mozjpeg_sys::jpeg_std_error(&mut err);
        handlers.error_exit = Some(error_exit);
        handlers.emit_message = Some(emit_message);
        cinfo.common.err = handlers;
        let created = catch_unwind(AssertUnwindSafe(|| {
            mozjpeg_sys::jpeg_CreateDecompress(
                &mut cinfo,
                JPEG_LIB_VERSION,
                std::mem::size_of::<jpeg_decompress_struct>(),
            );
        }));
        if let Err(payload) = created {
            return Err(payload_message(payload));
        }
        let cinfo_ptr: *mut jpeg_decompress_struct = &mut cinfo;
        let result = catch_unwind(AssertUnwindSafe(|| {
            let cinfo = &mut *cinfo_ptr;
            mozjpeg_sys::jpeg_mem_src(cinfo, bytes.as_ptr(), len);
            body(cinfo)
        }));
        mozjpeg_sys::jpeg_destroy_decompress(&mut cinfo);
        result.unwrap_or_else(|payload| Err(payload_message(payload)))
    }
}

/// The message of a caught unwind: the library's, or (a bug here) a panic's own.
fn payload_message(payload: Box<dyn std::any::Any + Send>) -> String {
    match payload.downcast::<LibraryError>() {
        Ok(e) => e.0,
        Err(payload) => match payload.downcast::<String>() {
            Ok(s) => format!("internal error in the JPEG decoder: {s}"),
            Err(_) => "internal error in the JPEG decoder".to_owned(),
        },
    }
}
