//! Without a window system the viewer says so in one line and exits with status 1: no panic,
//! no path into winit's sources.

use std::process::Command;

#[test]
fn no_display_is_one_line() {
    let out = Command::new(env!("CARGO_BIN_EXE_gtubes-view"))
        .arg("demo")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .output()
        .expect("run gtubes-view");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(
        err,
        "gtubes-view: cannot open a window: no display (DISPLAY/WAYLAND_DISPLAY unset)\n"
    );
}
