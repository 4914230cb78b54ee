fn main() {
    eprintln!("linkdump: not built yet");
    std::process::exit(2);
}
