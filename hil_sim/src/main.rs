fn main() {
    eprintln!("hil_sim: not built yet");
    std::process::exit(2);
}
