#![no_main]
// Harness `hubs` of ikt_fuzz::HARNESSES (what it feeds and checks is documented there).
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let f = ikt_fuzz::HARNESSES.iter().find(|(name, _)| *name == "hubs").map(|(_, f)| *f);
    if let Some(f) = f {
        f(data);
    }
});
