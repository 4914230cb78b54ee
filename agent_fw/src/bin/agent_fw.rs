fn main() {
    eprintln!("agent_fw: onboard program not built yet");
    std::process::exit(2);
}
