//! A message declaring a 2³¹-element `DVLBeam[]` must not make the decoder
//! allocate for the declared count. Measured with a counting global
//! allocator (this test binary only): the largest single allocation during
//! the decode must stay small.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use dvl_gapfill_msgs::dvl_msgs::{Dvl, DvlBeam};
use dvl_gapfill_msgs::{decode, encode, MsgError};

struct Counting;

static TRACK: AtomicBool = AtomicBool::new(false);
static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if TRACK.load(Ordering::Relaxed) {
            LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if TRACK.load(Ordering::Relaxed) {
            LARGEST.fetch_max(new_size, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Byte offset of the `beams` length in an encoded [`Dvl`] with frame
/// `"dvl_a50"` and an empty covariance (see the unit test for the layout).
const BEAMS_LEN_AT: usize = 4 + 80;

fn crafted(declared: u32) -> Vec<u8> {
    let m = Dvl { header: dvl_gapfill_msgs::std_msgs::Header::new(Default::default(), "dvl_a50"), ..Dvl::default() };
    let bytes = encode(&m).unwrap();
    assert_eq!(bytes[BEAMS_LEN_AT..BEAMS_LEN_AT + 4], [0, 0, 0, 0], "layout assumption");
    let mut out = bytes[..BEAMS_LEN_AT].to_vec();
    out.extend_from_slice(&declared.to_le_bytes());
    out.extend_from_slice(&[0; 4]);
    // A few real elements, then the input ends.
    let beam = encode(&DvlBeam { id: 0, velocity: 0.1, valid: true, ..DvlBeam::default() }).unwrap();
    for _ in 0..3 {
        out.extend_from_slice(&beam[4..]);
        out.extend_from_slice(&[0; 7]); // pad the 41-byte element to 48
    }
    out
}

#[test]
fn huge_declared_sequence_allocates_nothing_big() {
    let payload = crafted(1 << 31);
    LARGEST.store(0, Ordering::Relaxed);
    TRACK.store(true, Ordering::Relaxed);
    let r = decode::<Dvl>(&payload);
    TRACK.store(false, Ordering::Relaxed);
    assert!(matches!(r, Err(MsgError::Cdr(_))), "{r:?}");
    let largest = LARGEST.load(Ordering::Relaxed);
    assert!(largest < 64 * 1024, "decode made a {largest}-byte allocation for a 2^31-element sequence");

    // Control: the crafted bytes are exactly the prefix of a real message
    // with 3 beams except for the declared length, so the failure above is
    // the length, not a malformed layout.
    let beam = DvlBeam { id: 0, velocity: 0.1, valid: true, ..DvlBeam::default() };
    let real = Dvl {
        header: dvl_gapfill_msgs::std_msgs::Header::new(Default::default(), "dvl_a50"),
        beams: vec![beam.clone(), beam.clone(), beam],
        ..Dvl::default()
    };
    let real = encode(&real).unwrap();
    let mut expected = real[..payload.len()].to_vec();
    expected[BEAMS_LEN_AT..BEAMS_LEN_AT + 4].copy_from_slice(&(1u32 << 31).to_le_bytes());
    assert_eq!(payload, expected);
    assert_eq!(decode::<Dvl>(&real).unwrap().beams.len(), 3);
}
