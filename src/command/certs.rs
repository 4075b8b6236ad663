//! `reorient certs`: a deployment's CA and host certificates (`bridge::certs`).

use anyhow::Context;

use crate::cli::CertsArgs;

pub fn run(args: &CertsArgs) -> anyhow::Result<()> {
    let hosts: Vec<&str> = args.hosts.iter().map(String::as_str).collect();
    let name = args.out.file_name().map_or("deployment".into(), |n| n.to_string_lossy().into_owned());
    let deployment = bridge::certs::Deployment::make(&name, &hosts).context("--hosts")?;
    let files = deployment.write(&args.out)?;
    println!("certs: CA {}", args.out.join("ca.pem").display());
    for (host, f) in hosts.iter().zip(&files) {
        println!("certs: host {host}: certificate {}, key {}", f.certificate.display(), f.key.display());
    }
    println!("certs: the CA's key was not kept; keep the host keys off the repository");
    Ok(())
}
