# The clips `matcha source` fetches when audio.source does not exist (datasets/ycb_impact/README.md):
# the clips of the Matcha authors' release, github.com/xf-zhao/Matcha-agent at the commit below: clips are its
# train clips (audio.source), test_clips its test clips (audio.test_source, fetched when that folder
# does not exist). path: below the source folder, as `prepare` reads it; release: the path in the repository.
# Written by scripts/release_manifest.py from a byte-identical copy; sizes in bytes.
repository: xf-zhao/Matcha-agent
commit: 4b198ba531136ef0adeaca3c3ac94b2a732dafd1
clips:
- {path: ceramic/Clip_1.wav, release: Sound/resources/ceramic/train/Clip_1.wav, size: 136240, sha256: aa8f1b98cbba64bd607b95d9e5850b7546a6be2ed7a1bad5ad331164d52a2c64}
- {path: ceramic/Clip_2.wav, release: Sound/resources/ceramic/train/Clip_2.wav, size: 136240, sha256: 9493a6368cd8ef0601056e39b322cc02690ad28cebc5a1fa6ac92a2f3b88a67d}
- {path: ceramic/Clip_3.wav, release: Sound/resources/ceramic/train/Clip_3.wav, size: 136240, sha256: 64c221c3c371ece5abaa756fb969c749a1dfcd1c40b4bd1ac8ca178854a75193}
- {path: ceramic/Clip_4.wav, release: Sound/resources/ceramic/train/Clip_4.wav, size: 136240, sha256: 921338be759dc6b33c4f7d756799336c7391b0b5b3b480d798208980ae0cfccb}
- {path: ceramic/Clip_5.wav, release: Sound/resources/ceramic/train/Clip_5.wav, size: 136240, sha256: 71de7fc246bf6b465e2d94576e88a85e935f7403856d32f160bf7620b778118a}
- {path: ceramic/Clip_6.wav, release: Sound/resources/ceramic/train/Clip_6.wav, size: 136240, sha256: 9f333419e778544108f3523b76763d99b947a89668a80a7b4e9cadff1cb6d34f}
- {path: ceramic/Clip_7.wav, release: Sound/resources/ceramic/train/Clip_7.wav, size: 136240, sha256: d6438f0862914753ffa0919fa48c3d321f8240b7b6d80b1bcf1e0383680fbc82}
- {path: ceramic/Clip_8.wav, release: Sound/resources/ceramic/train/Clip_8.wav, size: 136240, sha256: bfb1f466fe9ec6a86809b13484ebf8e2d6227fd24b8e1f6ea9961e86063dcf4c}
- {path: ceramic/Clip_9.wav, release: Sound/resources/ceramic/train/Clip_9.wav, size: 136240, sha256: fda26ed35c8b978c3563a232ea798f5e5215a7990091f034a3aa4dcd0b227425}
- {path: ceramic/Clip_10.wav, release: Sound/resources/ceramic/train/Clip_10.wav, size: 136240, sha256: 46522710f7115fb13af59d74ca56b27b148b79b4739f4aed3a4b68057ebd0f75}
- {path: ceramic/Clip_11.wav, release: Sound/resources/ceramic/train/Clip_11.wav, size: 136240, sha256: d8a3d19601061e95530a7b70fc553a35b767e6c350e8edff531e1c86cdbd77e9}
- {path: ceramic/Clip_12.wav, release: Sound/resources/ceramic/train/Clip_12.wav, size: 136240, sha256: e099ea5b5694bb9ee0a337adb05970409f799b0e6ac7c2d3607c4f517896f503}
- {path: ceramic/Clip_13.wav, release: Sound/resources/ceramic/train/Clip_13.wav, size: 136240, sha256: e83109bbabd27bafa8e73c7e392b78b5eb8e1f2ec58fa9486a72410ee01c9e92}
- {path: ceramic/Clip_14.wav, release: Sound/resources/ceramic/train/Clip_14.wav, size: 136240, sha256: d01c368df3692bba5db644394e8b4e178a44487f2ed9246c4ff9ff6231a71832}
- {path: ceramic/Clip_15.wav, release: Sound/resources/ceramic/train/Clip_15.wav, size: 136240, sha256: 62a09c086faf4ccbf7c09898fbe625ceebe8a36208a72dacef9068e89131fcb2}
- {path: ceramic/Clip_16.wav, release: Sound/resources/ceramic/train/Clip_16.wav, size: 136240, sha256: 573eac4948f17fcfa88270555b8727c6be72952c5352f0713e5d5173cd0671c7}
- {path: ceramic/Clip_17.wav, release: Sound/resources/ceramic/train/Clip_17.wav, size: 136240, sha256: 4daad03d4748caa849868c853dfad958d8d06f52934e946108269180295b085b}
- {path: ceramic/Clip_18.wav, release: Sound/resources/ceramic/train/Clip_18.wav, size: 136240, sha256: 6fa48f8d70129892d0ee4fa15dc9116f7a25031e67386d72ee9cb829a17d6a3f}
- {path: ceramic/Clip_19.wav, release: Sound/resources/ceramic/train/Clip_19.wav, size: 136240, sha256: 07dfbafd9963a404f5480e2f594de26fae5cf39e2f95c738ed45e1f033b800fd}
- {path: ceramic/Clip_20.wav, release: Sound/resources/ceramic/train/Clip_20.wav, size: 136240, sha256: 29a45a64f627c94e388028d1ddaa502daf0411faf9803f32993a99cbcfbd5098}
- {path: ceramic/Clip_21.wav, release: Sound/resources/ceramic/train/Clip_21.wav, size: 136240, sha256: 564cad2f4db55b7fd94d3c7e9474428b98520354afb39bf517c24ebf873e56c1}
- {path: ceramic/Clip_22.wav, release: Sound/resources/ceramic/train/Clip_22.wav, size: 136240, sha256: 6bc56a73402787d213fba333131d2d812edf984e5821ed38f72cd3383fc39148}
- {path: ceramic/Clip_23.wav, release: Sound/resources/ceramic/train/Clip_23.wav, size: 136240, sha256: 23f755d4cdd1a07d9c0f997c5070c35229168ada56135ed5c6f4bbba57aa0362}
- {path: ceramic/Clip_24.wav, release: Sound/resources/ceramic/train/Clip_24.wav, size: 136240, sha256: 10242056230a84fc197616d531b8d79502388e607fcde1534752a8cdcfbe84fd}
- {path: ceramic/Clip_25.wav, release: Sound/resources/ceramic/train/Clip_25.wav, size: 136240, sha256: b6795850563583c6eb2535623f0b05f7befd3510a0acac0fb3031c9a520eed14}
- {path: glass/Clip_1.wav, release: Sound/resources/glass/train/Clip_1.wav, size: 85504, sha256: af6e4092f86c0f61208350d72a695609ced4eb233ab3d6b846b7658ec387e437}
- {path: glass/Clip_2.wav, release: Sound/resources/glass/train/Clip_2.wav, size: 85504, sha256: afdab178f0f6fd4794d9991bd65ae34a94281548df5b2ad2ef50e8c928783e6c}
- {path: glass/Clip_3.wav, release: Sound/resources/glass/train/Clip_3.wav, size: 85504, sha256: 8928694c11282c5aa75dbbcc199d31eb17096c968cfe20c6ffa05b6fe15c6fa4}
- {path: glass/Clip_4.wav, release: Sound/resources/glass/train/Clip_4.wav, size: 85504, sha256: 2fec0c3ef35040510bb3974c8a8055c33934abaf09c2ad99e71aeb0402c8e5b6}
- {path: glass/Clip_5.wav, release: Sound/resources/glass/train/Clip_5.wav, size: 85504, sha256: 49ae66288070b14274bdc04b2516c56eb908ed7b86ee9fbf112910852f7ef9b6}
- {path: glass/Clip_6.wav, release: Sound/resources/glass/train/Clip_6.wav, size: 85504, sha256: 6d933768da985845b08c173007544adab5489d3536fdcf19b15bfe917d646cd9}
- {path: glass/Clip_7.wav, release: Sound/resources/glass/train/Clip_7.wav, size: 85504, sha256: e168797f9e6aec5cf1bb995b8ddd75b06d202e304741db6b35a876b3a3cd11d6}
- {path: glass/Clip_8.wav, release: Sound/resources/glass/train/Clip_8.wav, size: 85504, sha256: 37fa11a2ce4c7bf7b798b804d58fb85207d35141610ad7347fa3d85377ad7014}
- {path: glass/Clip_9.wav, release: Sound/resources/glass/train/Clip_9.wav, size: 85504, sha256: c642bbafc07318c574377263a37ec3223e9f9db0c8b7d335a3e61fa5063b6c6d}
- {path: glass/Clip_10.wav, release: Sound/resources/glass/train/Clip_10.wav, size: 85504, sha256: 5b85c99a9f326a54411176104dba1ea8a07bc6ddb4bbd102eefec4bc16b70d9d}
- {path: glass/Clip_11.wav, release: Sound/resources/glass/train/Clip_11.wav, size: 85504, sha256: a89c2a5166be1e30cdc882132ec1ec914a3e6839950aac65bcb79059c93069c7}
- {path: glass/Clip_12.wav, release: Sound/resources/glass/train/Clip_12.wav, size: 85504, sha256: a60ca3a8fce4a34b632437d86d3866e3abcb1613a26539e48b704397828600c9}
- {path: glass/Clip_13.wav, release: Sound/resources/glass/train/Clip_13.wav, size: 85504, sha256: 9792a2f77459ee537b770d9bcdf9fbf318e71f6b8ec416d8c2695f19b2a520f1}
- {path: glass/Clip_14.wav, release: Sound/resources/glass/train/Clip_14.wav, size: 85504, sha256: 480d6fefd27b0a71b86e8b802018415997a1f2879f14434fa4b3670a12ae1fa7}
- {path: glass/Clip_15.wav, release: Sound/resources/glass/train/Clip_15.wav, size: 85504, sha256: 3942f6258dfce1cf3a016712c3c10445051b11e7f3c2dabdbcdd24b214a6afd0}
- {path: glass/Clip_16.wav, release: Sound/resources/glass/train/Clip_16.wav, size: 85504, sha256: c72412c1334b528ccaa5f49ef5228e94a3a345422f8339db262918984dd647eb}
- {path: glass/Clip_17.wav, release: Sound/resources/glass/train/Clip_17.wav, size: 85504, sha256: 8731233ffd7251da3eb20adf56dd35918815cdcdab511c11e5dc4a07d191ed1b}
- {path: glass/Clip_18.wav, release: Sound/resources/glass/train/Clip_18.wav, size: 85504, sha256: 6b97ab63f69a4710a1040236ab6cb7eab52e3a58480a66586a806f40672e9e04}
- {path: glass/Clip_19.wav, release: Sound/resources/glass/train/Clip_19.wav, size: 85504, sha256: 3578e49151e23edba71a39252239c69d4ece463be15d4a4087cf1d1db0113168}
- {path: metal/Clip_1.wav, release: Sound/resources/metal/train/Clip_1.wav, size: 90688, sha256: 027c9b8bff530bcfbb7e31973db62ff1f3b7060edcd676354a49ee3412b217f4}
- {path: metal/Clip_2.wav, release: Sound/resources/metal/train/Clip_2.wav, size: 90688, sha256: 15b4c46bc9b95388ad5ea7400b59c774094e75193b04122f46d8b141256eb6ac}
- {path: metal/Clip_3.wav, release: Sound/resources/metal/train/Clip_3.wav, size: 90688, sha256: 20b6e52aa15235c00c5cabc61882a9f46f443ec34b0f2fcefdc0275366f6a844}
- {path: metal/Clip_4.wav, release: Sound/resources/metal/train/Clip_4.wav, size: 90688, sha256: c6b2ed536365838cb646320f5c0d48785f1293d4d960a338c9444794d50dd48b}
- {path: metal/Clip_5.wav, release: Sound/resources/metal/train/Clip_5.wav, size: 90688, sha256: 6f74dfd3c1d20d952bbddd38c404f31e240367c6136b520ef85e007029df9e6d}
- {path: metal/Clip_6.wav, release: Sound/resources/metal/train/Clip_6.wav, size: 90688, sha256: 598ff240632deda124757ce9f15eb038628b1145b044d45a5a42cf976e467cbb}
- {path: metal/Clip_7.wav, release: Sound/resources/metal/train/Clip_7.wav, size: 90688, sha256: 305be6356ffb92fc169525322e2aba4c866dc13cdb4e7338d15cdeb1debb8b60}
- {path: plastic/Clip_1.wav, release: Sound/resources/plastic/train/Clip_1.wav, size: 110192, sha256: ae830919fac5d09057aab1b8f8bb1636831c0ba7cf84f29405008762926898f9}
- {path: plastic/Clip_2.wav, release: Sound/resources/plastic/train/Clip_2.wav, size: 110192, sha256: c5f28e4fbdd83d10d64aabf8382148d9315e9f28772af65cb6d0f09b3a541b29}
- {path: plastic/Clip_3.wav, release: Sound/resources/plastic/train/Clip_3.wav, size: 110192, sha256: 2e19af8b90bbfde68f10a31d66fe1f78e8b166a10b8bbfcbc6eb0e1795d3ec37}
- {path: plastic/Clip_4.wav, release: Sound/resources/plastic/train/Clip_4.wav, size: 110192, sha256: 358038dafc21bad4aff3fda68612e098580742c7745b80e97dfb987383555d74}
- {path: plastic/Clip_5.wav, release: Sound/resources/plastic/train/Clip_5.wav, size: 110192, sha256: a4d6fd21187ec2ef69253c2c9c613d3ae318c902abb4fce19d41215a329fea83}
- {path: plastic/Clip_6.wav, release: Sound/resources/plastic/train/Clip_6.wav, size: 110192, sha256: 302b719e5baed7d1f3689b25ecb82173832d85dd768f9f3c78dbd5b9ceeaceb5}
- {path: plastic/Clip_7.wav, release: Sound/resources/plastic/train/Clip_7.wav, size: 110192, sha256: 7746341a3ca4deda761243594148799507e52c85f6ca59308950da7fb41c4118}
- {path: plastic/Clip_8.wav, release: Sound/resources/plastic/train/Clip_8.wav, size: 110192, sha256: 8bcb353de8fdfe912eb7ad29d931167cdf020233a5dd54ca24735b4d8f2a601f}
- {path: plastic/Clip_9.wav, release: Sound/resources/plastic/train/Clip_9.wav, size: 110192, sha256: 9b150299cdecd2cb3270ce403797c1f1e580816a30bca95636a27c567f64db21}
- {path: plastic/Clip_10.wav, release: Sound/resources/plastic/train/Clip_10.wav, size: 110192, sha256: 7fe74361b3be0a4e10f3b4297dfa219b1d42352f4340d0fe20b48f866e751fb4}
- {path: plastic/Clip_11.wav, release: Sound/resources/plastic/train/Clip_11.wav, size: 110192, sha256: 6ea674b5c9d014ad72d546bd9778ed94060803228598e7741c1041718283e017}
- {path: plastic/Clip_12.wav, release: Sound/resources/plastic/train/Clip_12.wav, size: 110192, sha256: 87a50b47d75d1da1d2ddf76927e8f2ed3f08cb907a46b794bf1aca47d6de96d7}
- {path: plastic/Clip_13.wav, release: Sound/resources/plastic/train/Clip_13.wav, size: 110192, sha256: c2f02ded99f9a62c0971e4aeab098f08974d47ef4a87d5c09dd9da6bebb2ad22}
test_clips:
- {path: ceramic/Clip_1.wav, release: Sound/resources/ceramic/test/Clip_1.wav, size: 77908, sha256: b5ba11a46b7151be6832128ce2e56fb5bfa99d5821b3639882576520dc8d3172}
- {path: ceramic/Clip_2.wav, release: Sound/resources/ceramic/test/Clip_2.wav, size: 77908, sha256: 724ff56385ac1dea90c88a763ccad9b40e3618e99d2bfdb6712322176c562474}
- {path: ceramic/Clip_3.wav, release: Sound/resources/ceramic/test/Clip_3.wav, size: 77908, sha256: e9cb8321b148a7c891705b25d175503cd28ddd8663020e798fe84e1bb29e955d}
- {path: ceramic/Clip_4.wav, release: Sound/resources/ceramic/test/Clip_4.wav, size: 77908, sha256: 700d3aa00ce9cd6b6eae7b4ab5724bce3c42e656711723d9f080b96cef10607a}
- {path: ceramic/Clip_5.wav, release: Sound/resources/ceramic/test/Clip_5.wav, size: 77908, sha256: c675915c34901420972d749396e229fcaae274387e99ac439bb798dd717a84db}
- {path: glass/Clip_1.wav, release: Sound/resources/glass/test/Clip_1.wav, size: 85504, sha256: 6e003ea4ac5ee36074674e2e323bc016d41afde8f3bb932fe25ac719bfcd8a75}
- {path: glass/Clip_2.wav, release: Sound/resources/glass/test/Clip_2.wav, size: 85504, sha256: 19d1d105b95aa40e38109bfaa13ab8b0cbb57cc83a3aab3debf4dc92bbd4b6b0}
- {path: glass/Clip_3.wav, release: Sound/resources/glass/test/Clip_3.wav, size: 85504, sha256: 592207132e8a54ba48d2ea30b5eae44469a4a636c8be278d4c689b4f6be88f71}
- {path: glass/Clip_4.wav, release: Sound/resources/glass/test/Clip_4.wav, size: 85504, sha256: 74f48fcf81d47a4cde96c6faa3d8158109b70187caa0473a312f420affc676e6}
- {path: glass/Clip_5.wav, release: Sound/resources/glass/test/Clip_5.wav, size: 85504, sha256: 623de60a00ec3b8375a3754b576d1139d81d5acb8ba4a0333edb20758e5fc0ce}
- {path: metal/Clip_8.wav, release: Sound/resources/metal/test/Clip_8.wav, size: 90688, sha256: 99d4401c4471245f34014a8e051231eec191cc699283b481928d84fb1c3c6835}
- {path: metal/Clip_9.wav, release: Sound/resources/metal/test/Clip_9.wav, size: 275528, sha256: f195d5a955d8a22d461a6766536f8745148e3ed928f967d4ec50a6dc2956dea9}
- {path: plastic/Clip_1.wav, release: Sound/resources/plastic/test/Clip_1.wav, size: 87404, sha256: 2f0ce40fc675bfbea308f1f67ddfc49c5cc242ceeca1cd79990a5fe80a15ffa9}
- {path: plastic/Clip_2.wav, release: Sound/resources/plastic/test/Clip_2.wav, size: 87404, sha256: b1d27a2a3eba65140785cebb14e2cf9134c4858b34190ffb6ece13ccdf5b9d7f}
- {path: plastic/Clip_3.wav, release: Sound/resources/plastic/test/Clip_3.wav, size: 87404, sha256: e148386730b92ebcebd306bcab3ddcae49d046ee9e461d9b5d05ca106cd24627}
